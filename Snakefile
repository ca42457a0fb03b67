# yodo: "You Only Demonstrate Once" (RSS 2022) rebuilt in simulation.
#   snakemake --cores 2                                        full reproduction (conf/pipeline/default.yaml)
#   snakemake --cores 2 --configfile conf/pipeline/smoke.yaml  CI-sized end-to-end run
# Every rule calls `yodo <stage>` with Hydra overrides; stage configs live in conf/.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "conf/pipeline/default.yaml"


validate(config, "workflow/schemas/config.schema.yaml")

RESULTS = config["results_dir"]


include: "workflow/rules/common.smk"
include: "workflow/rules/assets.smk"
include: "workflow/rules/nunocs.smk"
include: "workflow/rules/oracle.smk"
include: "workflow/rules/demo.smk"
include: "workflow/rules/baselines.smk"
include: "workflow/rules/trials.smk"


rule all:
    input:
        expand(f"{RESULTS}/assets/{{category}}", category=config["categories"]),
        expand(f"{RESULTS}/nunocs/{{category}}/metrics.json", category=config["categories"]),
        f"{RESULTS}/oracle/summary.json",
        demo_files("parse_metrics.json"),
        demo_files("parse.png"),
        baseline_metric_files(),
        f"{RESULTS}/tables/trials.md",
        f"{RESULTS}/paper/summary.json",
        f"{RESULTS}/paper/fig5c_last_inch.png",
        f"{RESULTS}/paper/fig5d_obstacles.png",
    default_target: True
