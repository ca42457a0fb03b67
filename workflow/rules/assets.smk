# Procedural object categories: meshes, exact convex collision parts, receptacles.


rule assets:
    output:
        directory(f"{RESULTS}/assets/{{category}}"),
    log:
        f"{RESULTS}/logs/assets/{{category}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/assets/{{category}}.tsv"
    params:
        generator_count=config["assets"]["generator_count"],
        generator_seed=config["seed"],
        run_dir=lambda w, output: hydra_beside(output[0]),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "yodo assets category={wildcards.category} out_dir={output} "
        "category.generator.count={params.generator_count} category.generator.seed={params.generator_seed} "
        "hydra.run.dir={params.run_dir} > {log} 2>&1"
