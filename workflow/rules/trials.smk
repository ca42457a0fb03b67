import os


# The paper's methods on the test instances (config trials): one job per (method, task,
# tolerance, layout, instance) runs its seeded trials and writes one JSON line per trial; the
# tables are made from those records alone.


rule trials:
    input:
        unpack(trial_inputs),
    output:
        f"{RESULTS}/trials/{{method}}/{{task}}/{{tolerance}}_{{layout}}/{{instance}}.jsonl",
    log:
        f"{RESULTS}/logs/trials/{{method}}/{{task}}_{{tolerance}}_{{layout}}_{{instance}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/trials/{{method}}/{{task}}_{{tolerance}}_{{layout}}_{{instance}}.tsv"
    params:
        tolerance=lambda w: "null" if w.tolerance == "none" else w.tolerance,
        obstacle=lambda w: "true" if w.layout == "wall" else "false",
        trials=config["trials"]["trials_per_setting"],
        seed=config["seed"],
        assets=f"{RESULTS}/assets",
        nunocs=f"{RESULTS}/nunocs",
        baselines=f"{RESULTS}/baselines",
        demo=lambda w, input: f"demo={input.demo}" if "demo" in input.keys() else "demo=null",
        run_dir=lambda w: f"{RESULTS}/trials/.hydra_run/{w.method}_{w.task}_{w.tolerance}_{w.layout}_{w.instance}",
    threads: 1
    shell:
        "yodo trials method={wildcards.method} task={wildcards.task} "
        "tolerance_mm={params.tolerance} obstacle={params.obstacle} instance={wildcards.instance} "
        "trials={params.trials} seed={params.seed} assets_dir={params.assets} "
        "nunocs_dir={params.nunocs} baselines_dir={params.baselines} {params.demo} out={output} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"


rule tables:
    input:
        records=trial_files(),
        paper=os.path.join(workflow.basedir, "data", "paper_tables.json"),
    output:
        f"{RESULTS}/tables/trials.md",
        f"{RESULTS}/tables/trials.csv",
        multiext(f"{RESULTS}/paper/table_I", ".csv", ".tex"),
        multiext(f"{RESULTS}/paper/table_II", ".csv", ".tex"),
        multiext(f"{RESULTS}/paper/table_III", ".csv", ".tex"),
        f"{RESULTS}/paper/tables.md",
        f"{RESULTS}/paper/failures.csv",
        f"{RESULTS}/paper/summary.json",
        multiext(f"{RESULTS}/paper/fig5c_last_inch", ".png", ".svg"),
        multiext(f"{RESULTS}/paper/fig5d_obstacles", ".png", ".svg"),
    log:
        f"{RESULTS}/logs/tables/trials.log",
    benchmark:
        f"{RESULTS}/benchmarks/tables/trials.tsv"
    params:
        inputs=lambda w, input: ",".join(input.records),
        out_dir=lambda w, output: os.path.dirname(output[0]),
        paper_dir=lambda w, output: os.path.dirname(output[-1]),
        run_dir=f"{RESULTS}/tables/.hydra_run",
    shell:
        "yodo tables 'inputs=[{params.inputs}]' out_dir={params.out_dir} paper={input.paper} "
        "paper_dir={params.paper_dir} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
