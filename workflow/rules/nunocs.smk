# NUNOCS: synthetic data (train instances), the net, and its evaluation on held-out test scenes.


rule datagen:
    input:
        f"{RESULTS}/assets/{{category}}",
    output:
        directory(f"{RESULTS}/nunocs/{{category}}/data_train"),
    log:
        f"{RESULTS}/logs/datagen/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/datagen/{{category}}.tsv"
    params:
        samples=config["nunocs"]["samples"],
        seed=config["seed"],
        run_dir=lambda w, output: hydra_beside(output[0]),
    threads: 2
    # First of all: the nets, the parses and most trial jobs wait on it, and a two-core job
    # starts only when both cores are free at once. Without a priority the gear data waited
    # behind the one-core jobs for over 100 minutes of a timed run (docs/studies_and_report.md).
    priority: 20
    resources:
        mem_mb=4000,
        # 517-562 s for 8000 samples on 2 workers.
        runtime=runtime_min(0.07 * config["nunocs"]["samples"]),
    shell:
        "yodo datagen category={wildcards.category} split=train assets_dir={input} out_dir={output} "
        "samples={params.samples} seed={params.seed} workers={threads} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"


rule datagen_eval:
    input:
        f"{RESULTS}/assets/{{category}}",
    output:
        directory(f"{RESULTS}/nunocs/{{category}}/data_test"),
    log:
        f"{RESULTS}/logs/datagen_eval/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/datagen_eval/{{category}}.tsv"
    params:
        samples=config["nunocs"]["eval_samples"],
        # Fresh scenes: a seed stream of its own, never the training one.
        seed=config["seed"] + 1000003,
        run_dir=lambda w, output: hydra_beside(output[0]),
    threads: 2
    resources:
        mem_mb=4000,
        runtime=runtime_min(0.07 * config["nunocs"]["eval_samples"]),
    shell:
        "yodo datagen category={wildcards.category} split=test assets_dir={input} out_dir={output} "
        "samples={params.samples} seed={params.seed} workers={threads} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"


rule train_nunocs:
    input:
        data=f"{RESULTS}/nunocs/{{category}}/data_train",
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        model=f"{RESULTS}/nunocs/{{category}}/model.pt",
        train_log=f"{RESULTS}/nunocs/{{category}}/train_log.json",
    log:
        f"{RESULTS}/logs/train_nunocs/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_nunocs/{{category}}.tsv"
    params:
        profile=config["profile"],
        seed=config["seed"],
        out_dir=lambda w, output: parent(output.model),
        overrides="",
    # One torch thread: on 2 shared cores, 2 threads ran ~5x slower than 1 under load.
    threads: 1
    priority: 10  # the longest one-core jobs, at the head of the parses and most trials
    resources:
        mem_mb=TRAIN_MEM_MB,
        runtime=TRAIN_RUNTIME["nunocs"][config["profile"]],
        gpu=training_gpus(),
    shell:
        TRAIN_NUNOCS


rule eval_nunocs:
    input:
        model=f"{RESULTS}/nunocs/{{category}}/model.pt",
        data=f"{RESULTS}/nunocs/{{category}}/data_test",
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        f"{RESULTS}/nunocs/{{category}}/metrics.json",
    log:
        f"{RESULTS}/logs/eval_nunocs/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/eval_nunocs/{{category}}.tsv"
    params:
        run_dir=lambda w, output: f"{parent(output[0])}/.hydra_run_eval",
        cell_start_views=config["nunocs"]["cell_start_views"],
    threads: 1
    resources:
        mem_mb=3000,
        runtime=runtime_min(60),
    shell:
        "yodo eval-nunocs category={wildcards.category} checkpoint={input.model} data_dir={input.data} "
        "assets_dir={input.assets} cell_start_views={params.cell_start_views} "
        "out={output} hydra.run.dir={params.run_dir} > {log} 2>&1"
