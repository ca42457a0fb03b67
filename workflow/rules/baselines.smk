import os


# The baselines (paper Sec. V-B): kPAM's and DON's training data, scans of the TRAINING instances.


rule baseline_data:
    input:
        f"{RESULTS}/assets/{{category}}",
    output:
        directory(f"{RESULTS}/baselines/data/{{category}}"),
    log:
        f"{RESULTS}/logs/baseline_data/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/baseline_data/{{category}}.tsv"
    params:
        placements=config["baselines"]["placements_per_instance"],
        azimuths=config["baselines"]["ring_azimuths"],
        seed=config["seed"],
        run_dir=lambda w, output: hydra_beside(output[0]),
    threads: 2
    resources:
        mem_mb=6000,
        # ~5 min a category at 2 rest poses x 91 camera poses per training instance.
        runtime=runtime_min(1.7 * config["baselines"]["placements_per_instance"]
                            * (9 * config["baselines"]["ring_azimuths"] + 1)),
    shell:
        "yodo baseline-data category={wildcards.category} assets_dir={input} out_dir={output} "
        "placements_per_instance={params.placements} ring_azimuths={params.azimuths} "
        "seed={params.seed} workers={threads} hydra.run.dir={params.run_dir} > {log} 2>&1"


# kPAM and kPAM 2.0 (variant kpam | kpam2): the keypoint net per category, then its own accuracy
# on the test instances in fresh cell scenes.
rule train_kpam:
    input:
        f"{RESULTS}/baselines/data/{{category}}",
    output:
        model=f"{RESULTS}/baselines/{{variant}}/{{category}}/model.pt",
        train_log=f"{RESULTS}/baselines/{{variant}}/{{category}}/train_log.json",
    wildcard_constraints:
        variant="kpam|kpam2",
    log:
        f"{RESULTS}/logs/train_kpam/{{variant}}_{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_kpam/{{variant}}_{{category}}.tsv"
    params:
        profile=config["profile"],
        seed=config["seed"],
        out_dir=lambda w, output: os.path.dirname(output.model),
    # One torch thread: on 2 shared cores, 2 threads ran ~5x slower than 1 under load (NUNOCS).
    threads: 1
    resources:
        mem_mb=TRAIN_MEM_MB,
        runtime=TRAIN_RUNTIME["kpam"][config["profile"]],
        gpu=training_gpus(),
    shell:
        "yodo train-kpam category={wildcards.category} variant={wildcards.variant} "
        "kpam_net={params.profile} seed={params.seed} data_dir={input} out_dir={params.out_dir} "
        "progress=false kpam_net.num_threads={threads} "
        "hydra.run.dir={params.out_dir}/.hydra_run_train > {log} 2>&1"


rule eval_kpam:
    input:
        model=f"{RESULTS}/baselines/{{variant}}/{{category}}/model.pt",
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        f"{RESULTS}/baselines/{{variant}}/{{category}}/metrics.json",
    wildcard_constraints:
        variant="kpam|kpam2",
    log:
        f"{RESULTS}/logs/eval_kpam/{{variant}}_{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/eval_kpam/{{variant}}_{{category}}.tsv"
    params:
        # The task envs take the folder of every category's assets.
        assets=lambda w, input: os.path.dirname(input.assets),
        views=config["baselines"]["eval_views"],
        seed=config["seed"],
        run_dir=lambda w, output: f"{os.path.dirname(output[0])}/.hydra_run_eval",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=runtime_min(60 + 2 * config["baselines"]["eval_views"]),
    shell:
        "yodo eval-kpam checkpoint={input.model} assets_dir={params.assets} views={params.views} "
        "seed={params.seed} out={output} hydra.run.dir={params.run_dir} > {log} 2>&1"


# DON: the descriptor net per category, the demo's keypoints in its descriptors per task, then
# its own correspondence accuracy on the test instances in fresh cell scenes.
rule train_don:
    input:
        data=f"{RESULTS}/baselines/data/{{category}}",
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        model=f"{RESULTS}/baselines/don/{{category}}/model.pt",
        train_log=f"{RESULTS}/baselines/don/{{category}}/train_log.json",
    log:
        f"{RESULTS}/logs/train_don/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_don/{{category}}.tsv"
    params:
        profile=config["profile"],
        seed=config["seed"],
        out_dir=lambda w, output: os.path.dirname(output.model),
    threads: 1
    resources:
        mem_mb=TRAIN_MEM_MB,
        runtime=TRAIN_RUNTIME["don"][config["profile"]],
        gpu=training_gpus(),
    shell:
        "yodo train-don category={wildcards.category} don_net={params.profile} seed={params.seed} "
        "data_dir={input.data} assets_dir={input.assets} out_dir={params.out_dir} "
        "don_net.num_threads={threads} hydra.run.dir={params.out_dir}/.hydra_run_train > {log} 2>&1"


rule don_keypoints:
    input:
        model=lambda w: f"{RESULTS}/baselines/don/{TASK_CATEGORY[w.task]}/model.pt",
        demo=f"{RESULTS}/demos/{{task}}/{config['trials']['demo_strategy']}/video.npz",
        truth=f"{RESULTS}/demos/{{task}}/{config['trials']['demo_strategy']}/ground_truth.npz",
        assets=lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        f"{RESULTS}/baselines/don/keypoints/{{task}}.json",
    log:
        f"{RESULTS}/logs/don_keypoints/{{task}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/don_keypoints/{{task}}.tsv"
    params:
        demo_dir=lambda w, input: os.path.dirname(input.demo),
        assets=lambda w, input: os.path.dirname(input.assets),
        run_dir=lambda w, output: f"{os.path.dirname(output[0])}/.hydra_run_{w.task}",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    shell:
        "yodo don-keypoints demo_dir={params.demo_dir} checkpoint={input.model} "
        "assets_dir={params.assets} out={output} hydra.run.dir={params.run_dir} > {log} 2>&1"


rule eval_don:
    input:
        model=f"{RESULTS}/baselines/don/{{category}}/model.pt",
        references=lambda w: don_reference_files(w.category),
        assets=f"{RESULTS}/assets/{{category}}",
    output:
        f"{RESULTS}/baselines/don/{{category}}/metrics.json",
    log:
        f"{RESULTS}/logs/eval_don/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/eval_don/{{category}}.tsv"
    params:
        references=lambda w, input: ",".join(input.references),
        assets=lambda w, input: os.path.dirname(input.assets),
        views=config["baselines"]["eval_views"],
        seed=config["seed"],
        run_dir=lambda w, output: f"{os.path.dirname(output[0])}/.hydra_run_eval",
    threads: 1
    resources:
        mem_mb=3000,
        # The same cell scenes as kPAM's, once per task of the category.
        runtime=runtime_min(60 + 6 * config["baselines"]["eval_views"]),
    shell:
        "yodo eval-don checkpoint={input.model} 'references=[{params.references}]' "
        "assets_dir={params.assets} views={params.views} seed={params.seed} out={output} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
