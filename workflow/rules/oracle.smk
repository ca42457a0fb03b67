# The privileged ORACLE (ground truth): proves every task setting solvable. Never a paper method.


rule oracle:
    input:
        lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        f"{RESULTS}/oracle/settings/{{task}}_{{tolerance}}_{{layout}}.json",
    log:
        f"{RESULTS}/logs/oracle/{{task}}_{{tolerance}}_{{layout}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/oracle/{{task}}_{{tolerance}}_{{layout}}.tsv"
    params:
        tolerance=lambda w: "null" if w.tolerance == "none" else w.tolerance,
        episodes=config["oracle"]["episodes"],
        seed=config["seed"],
        # The task envs take the folder of every category's assets.
        assets=lambda w, input: parent(input[0]),
        obstacle=lambda w: "true" if w.layout == "wall" else "false",
        run_dir=lambda w, output: f"{parent(output[0], 2)}/.hydra_run/{w.task}_{w.tolerance}_{w.layout}",
    threads: 1
    resources:
        mem_mb=2000,
        # 18-25 s for 20 episodes.
        runtime=runtime_min(30 + 2 * config["oracle"]["episodes"]),
    shell:
        "yodo oracle task={wildcards.task} tolerance_mm={params.tolerance} obstacle={params.obstacle} "
        "episodes={params.episodes} seed={params.seed} assets_dir={params.assets} out={output} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"


rule oracle_summary:
    input:
        oracle_setting_files(),
    output:
        f"{RESULTS}/oracle/summary.json",
    log:
        f"{RESULTS}/logs/oracle/summary.log",
    benchmark:
        f"{RESULTS}/benchmarks/oracle/summary.tsv"
    params:
        inputs=lambda w, input: ",".join(input),
        run_dir=lambda w, output: f"{parent(output[0])}/.hydra_run/summary",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "yodo oracle-summary 'inputs=[{params.inputs}]' out={output} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
