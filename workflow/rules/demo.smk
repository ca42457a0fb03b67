# One visual demonstration per task (config demos): recorded, parsed (never reading the ground
# truth), and the parse scored against it (scoring only).


rule record_demo:
    input:
        lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        video=f"{RESULTS}/demos/{{task}}/{{strategy}}/video.npz",
        truth=f"{RESULTS}/demos/{{task}}/{{strategy}}/ground_truth.npz",
        summary=f"{RESULTS}/demos/{{task}}/{{strategy}}/record.json",
    log:
        f"{RESULTS}/logs/record_demo/{{task}}_{{strategy}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/record_demo/{{task}}_{{strategy}}.tsv"
    params:
        out_dir=lambda w, output: parent(output.video),
        settings=lambda w: record_settings(w),
        # The task envs take the folder of every category's assets.
        assets=lambda w, input: parent(input[0]),
    threads: 1
    resources:
        mem_mb=6000,
        runtime=10,
    shell:
        RECORD_DEMO


rule parse_demo:
    input:
        video=f"{RESULTS}/demos/{{task}}/{{strategy}}/video.npz",
        model=lambda w: f"{RESULTS}/nunocs/{TASK_CATEGORY[w.task]}/model.pt",
        assets=lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        parsed=f"{RESULTS}/demos/{{task}}/{{strategy}}/parsed.npz",
        summary=f"{RESULTS}/demos/{{task}}/{{strategy}}/parsed.json",
        picture=f"{RESULTS}/demos/{{task}}/{{strategy}}/parse.png",
    log:
        f"{RESULTS}/logs/parse_demo/{{task}}_{{strategy}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/parse_demo/{{task}}_{{strategy}}.tsv"
    params:
        demo_dir=lambda w, input: parent(input.video),
        out_dir=lambda w, output: parent(output.parsed),
        # The folders above the category's net and assets.
        nunocs=lambda w, input: parent(input.model, 2),
        assets=lambda w, input: parent(input.assets),
        overrides="",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        PARSE_DEMO


rule score_demo:
    input:
        parsed=f"{RESULTS}/demos/{{task}}/{{strategy}}/parsed.npz",
        truth=f"{RESULTS}/demos/{{task}}/{{strategy}}/ground_truth.npz",
        assets=lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        f"{RESULTS}/demos/{{task}}/{{strategy}}/parse_metrics.json",
    log:
        f"{RESULTS}/logs/score_demo/{{task}}_{{strategy}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/score_demo/{{task}}_{{strategy}}.tsv"
    params:
        demo_dir=lambda w, input: parent(input.parsed),
        assets=lambda w, input: parent(input.assets),
        run_dir=lambda w, output: f"{parent(output[0])}/.hydra_run_score",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "yodo score-demo demo_dir={params.demo_dir} assets_dir={params.assets} out={output} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
