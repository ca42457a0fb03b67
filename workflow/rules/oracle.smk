# The privileged ORACLE (ground truth): proves every task setting solvable. Never a paper method.


def oracle_setting_files():
    return [f"{RESULTS}/oracle/settings/{s['task']}_{s.get('tolerance_mm', 'none')}.json"
            for s in config["oracle"]["settings"]]


TASK_CATEGORY = {"gear_insertion": "gear", "battery_standing": "battery",
                 "battery_assembly": "battery"}


rule oracle:
    input:
        lambda w: f"{RESULTS}/assets/{TASK_CATEGORY[w.task]}",
    output:
        f"{RESULTS}/oracle/settings/{{task}}_{{tolerance}}.json",
    log:
        f"{RESULTS}/logs/oracle/{{task}}_{{tolerance}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/oracle/{{task}}_{{tolerance}}.tsv"
    params:
        tolerance=lambda w: "null" if w.tolerance == "none" else w.tolerance,
        episodes=config["oracle"]["episodes"],
        seed=config["seed"],
        assets=f"{RESULTS}/assets",
    threads: 1
    shell:
        "yodo oracle task={wildcards.task} tolerance_mm={params.tolerance} "
        "episodes={params.episodes} seed={params.seed} assets_dir={params.assets} out={output} "
        "hydra.run.dir={RESULTS}/oracle/.hydra_run/{wildcards.task}_{wildcards.tolerance} > {log} 2>&1"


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
    shell:
        "yodo oracle-summary 'inputs=[{params.inputs}]' out={output} "
        "hydra.run.dir={RESULTS}/oracle/.hydra_run/summary > {log} 2>&1"
