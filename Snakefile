# yodo: "You Only Demonstrate Once" (RSS 2022) rebuilt in simulation.
#   snakemake --cores 2                                        full reproduction (conf/pipeline/default.yaml)
#   snakemake --cores 2 --configfile conf/pipeline/smoke.yaml  CI-sized end-to-end run
# Every rule calls `yodo <stage>` with Hydra overrides; stage configs live in conf/.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "conf/pipeline/default.yaml"


validate(config, "workflow/schemas/config.schema.yaml")

RESULTS = config["results_dir"]


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/assets.smk"
include: "workflow/rules/nunocs.smk"
include: "workflow/rules/oracle.smk"
include: "workflow/rules/demo.smk"
include: "workflow/rules/baselines.smk"
include: "workflow/rules/studies.smk"
include: "workflow/rules/trials.smk"


rule all:
    input:
        final_products(),
        f"{RESULTS}/paper/runtimes.csv",
    default_target: True
