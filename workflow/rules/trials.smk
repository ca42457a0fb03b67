import os


# The paper's methods on the test instances (config trials, the study "paper") and the studies
# (config studies): one job per (study, method, task, tolerance, layout) runs the seeded trials
# of every test instance, one start-up and model load for them all (~35-45 trials, minutes), and
# writes one JSON line per trial; the tables are made from those records alone.


rule trials:
    input:
        unpack(trial_inputs),
    output:
        f"{RESULTS}/trials/{{study}}/{{method}}/{{task}}/{{tolerance}}_{{layout}}.jsonl",
    log:
        f"{RESULTS}/logs/trials/{{study}}/{{method}}/{{task}}_{{tolerance}}_{{layout}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/trials/{{study}}/{{method}}/{{task}}_{{tolerance}}_{{layout}}.tsv"
    params:
        tolerance=lambda w: "null" if w.tolerance == "none" else w.tolerance,
        obstacle=lambda w: "true" if w.layout == "wall" else "false",
        trials=config["trials"]["trials_per_setting"],
        seed=config["seed"],
        # The folders the runner reads a method's files from, as this job sees RESULTS (the
        # folder above the assets' one): only the method's are inputs, the others go unread.
        assets=lambda w, input: os.path.dirname(input.assets),
        nunocs=lambda w, input: study_nunocs_dir(w.study, parent(input.assets, 2)),
        baselines=lambda w, input: f"{parent(input.assets, 2)}/baselines",
        demo=lambda w, input: f"demo={input.demo}" if "demo" in input.keys() else "demo=null",
        study=lambda w: f"study={w.study} study_kind={study(w.study)['kind']} "
        f"study_changes={hydra_list(study_changes(w.study))}",
        overrides=lambda w: " ".join(study(w.study).get("trials", [])),
        instances=lambda w: ",".join(trial_instances(TASK_CATEGORY[w.task])),
        run_dir=lambda w, output: f"{parent(output[0], 4)}/.hydra_run/"
        f"{w.study}_{w.method}_{w.task}_{w.tolerance}_{w.layout}",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=trials_runtime,
    # Minutes-long jobs at the default trials_per_setting: a cluster profile bundles them
    # (group-components); local runs ignore groups.
    group:
        "trials"
    shell:
        "yodo trials method={wildcards.method} task={wildcards.task} "
        "tolerance_mm={params.tolerance} obstacle={params.obstacle} 'instances=[{params.instances}]' "
        "trials={params.trials} seed={params.seed} assets_dir={params.assets} "
        "nunocs_dir={params.nunocs} baselines_dir={params.baselines} {params.demo} out={output} "
        "{params.study} {params.overrides} hydra.run.dir={params.run_dir} > {log} 2>&1"


rule tables:
    input:
        records=trial_files(),
        # A tracked file read in place: on Kubernetes it comes with the deployed sources, not
        # from the storage bucket.
        paper=local("data/paper_tables.json"),
    output:
        f"{RESULTS}/tables/trials.md",
        f"{RESULTS}/tables/trials.csv",
        *paper_reports("table_I", (".html", ".csv", ".tex"), "Tables I-III", table="I"),
        *paper_reports("table_II", (".html", ".csv", ".tex"), "Tables I-III", table="II"),
        *paper_reports("table_III", (".html", ".csv", ".tex"), "Tables I-III", table="III"),
        f"{RESULTS}/paper/tables.md",
        *paper_reports("failures", (".html", ".csv"), "Tables I-III", table="failure reasons"),
        f"{RESULTS}/paper/summary.json",
        *paper_reports("ablations", (".html",), "Ablations", table="ablations"),
        multiext(f"{RESULTS}/paper/ablations", ".csv", ".md", ".tex"),
        *paper_reports("disturbance", (".html",), "Fig. 5", panel="e (table)"),
        multiext(f"{RESULTS}/paper/disturbance", ".csv", ".md", ".tex"),
        f"{RESULTS}/paper/strategies.csv",
        *paper_reports("fig5a_placements", (".png",), "Fig. 5", panel="a"),
        f"{RESULTS}/paper/fig5a_placements.svg",
        *paper_reports("fig5b_strategies", (".png",), "Fig. 5", panel="b"),
        f"{RESULTS}/paper/fig5b_strategies.svg",
        *paper_reports("fig5c_last_inch", (".png",), "Fig. 5", panel="c"),
        f"{RESULTS}/paper/fig5c_last_inch.svg",
        *paper_reports("fig5d_obstacles", (".png",), "Fig. 5", panel="d"),
        f"{RESULTS}/paper/fig5d_obstacles.svg",
        *paper_reports("fig5e_disturbance", (".png",), "Fig. 5", panel="e"),
        f"{RESULTS}/paper/fig5e_disturbance.svg",
    log:
        f"{RESULTS}/logs/tables/trials.log",
    benchmark:
        f"{RESULTS}/benchmarks/tables/trials.tsv"
    params:
        inputs=lambda w, input: ",".join(input.records),
        out_dir=lambda w, output: os.path.dirname(output[0]),
        paper_dir=lambda w, output: os.path.dirname(output[-1]),
        run_dir=lambda w, output: f"{os.path.dirname(output[0])}/.hydra_run",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "yodo tables 'inputs=[{params.inputs}]' out_dir={params.out_dir} paper={input.paper} "
        "paper_dir={params.paper_dir} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"


# The running time of every job that the run's products needed, per rule, from their benchmark:
# files; it comes last (its inputs are the other products of rule all).
rule runtimes:
    input:
        products=final_products(),
    output:
        *paper_reports("runtimes", (".html",), "Running time", table="per rule"),
        multiext(f"{RESULTS}/paper/runtimes", ".csv", ".md"),
    log:
        f"{RESULTS}/logs/runtimes/runtimes.log",
    benchmark:
        f"{RESULTS}/benchmarks/runtimes/runtimes.tsv"
    params:
        # Every job's benchmark file, which are no inputs here: on Kubernetes they are in the
        # bucket, not in this job's folder (README, "Cluster").
        benchmarks=lambda w, output: f"{parent(output[0], 2)}/benchmarks",
        out_dir=lambda w, output: os.path.dirname(output[0]),
        run_dir=lambda w, output: f"{os.path.dirname(output[0])}/.hydra_run_runtimes",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "yodo runtimes benchmarks_dir={params.benchmarks} out_dir={params.out_dir} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
