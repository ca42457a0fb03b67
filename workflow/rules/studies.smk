# The studies' own upstream artifacts (config studies): a NUNOCS Net trained with the study's
# overrides on the paper's data, the demo videos recorded again with the study's overrides, and
# the demo videos (the paper's or its own) parsed again with the study's overrides (and its net).
# A study that changes none of them reuses the paper's; its trials are rule trials'.


rule study_record_demo:
    input:
        lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        video=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/video.npz",
        truth=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/ground_truth.npz",
        summary=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/record.json",
    log:
        f"{RESULTS}/logs/study_record_demo/{{study}}_{{task}}_{{strategy}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/study_record_demo/{{study}}_{{task}}_{{strategy}}.tsv"
    params:
        out_dir=lambda w, output: parent(output.video),
        settings=lambda w: record_settings(w, w.study),
        assets=lambda w, input: parent(input[0]),
    threads: 1
    resources:
        mem_mb=6000,
        runtime=10,
    shell:
        RECORD_DEMO


rule study_train_nunocs:
    input:
        data=f"{RESULTS}/nunocs/{{category}}/data_train",
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        model=f"{RESULTS}/studies/{{study}}/nunocs/{{category}}/model.pt",
        train_log=f"{RESULTS}/studies/{{study}}/nunocs/{{category}}/train_log.json",
    log:
        f"{RESULTS}/logs/study_train_nunocs/{{study}}_{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/study_train_nunocs/{{study}}_{{category}}.tsv"
    params:
        profile=config["profile"],
        seed=config["seed"],
        out_dir=lambda w, output: parent(output.model),
        overrides=lambda w: " ".join(study(w.study).get("nunocs", [])),
    threads: 1
    priority: 10  # as train_nunocs: long, and ahead of a study's parses and trials
    resources:
        mem_mb=TRAIN_MEM_MB,
        runtime=TRAIN_RUNTIME["nunocs"][config["profile"]],
        gpu=training_gpus(),
    shell:
        TRAIN_NUNOCS


rule study_parse_demo:
    input:
        video=lambda w: f"{RESULTS}/{f'studies/{w.study}/' if study(w.study).get('record') else ''}"
        f"demos/{w.task}/{w.strategy}/video.npz",
        model=lambda w: f"{study_nunocs_dir(w.study)}/{TASK_CATEGORY[w.task]}/model.pt",
        assets=lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        parsed=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/parsed.npz",
        summary=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/parsed.json",
        picture=f"{RESULTS}/studies/{{study}}/demos/{{task}}/{{strategy}}/parse.png",
    log:
        f"{RESULTS}/logs/study_parse_demo/{{study}}_{{task}}_{{strategy}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/study_parse_demo/{{study}}_{{task}}_{{strategy}}.tsv"
    params:
        demo_dir=lambda w, input: parent(input.video),
        out_dir=lambda w, output: parent(output.parsed),
        # The folders above the category's net (the study's or the paper's) and assets.
        nunocs=lambda w, input: parent(input.model, 2),
        assets=lambda w, input: parent(input.assets),
        overrides=lambda w: " ".join(study(w.study).get("parse", [])),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        PARSE_DEMO
