# yodo: "You Only Demonstrate Once" (RSS 2022) rebuilt in simulation.
#   snakemake --cores 2                                        full reproduction (conf/pipeline/default.yaml)
#   snakemake --cores 2 --configfile conf/pipeline/smoke.yaml  CI-sized end-to-end run
# Every rule calls `yodo <stage>` with Hydra overrides; stage configs live in conf/.
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "conf/pipeline/default.yaml"


# One line naming the key for a bad config, a study's overrides included (yodo/pipeline_config.py);
# then Snakemake's validation, which also fills in the schema's defaults.
if workflow.is_main_process:
    import sys

    from yodo.errors import ConfigError
    from yodo.pipeline_config import check

    try:
        check(config, "workflow/schemas/config.schema.yaml")
    except ConfigError as e:
        sys.exit(f"yodo: pipeline config: {e}")


validate(config, "workflow/schemas/config.schema.yaml")

RESULTS = config["results_dir"]

# A run killed with kill -9 leaves its locks behind; the same command again just goes on.
if workflow.is_main_process:
    from yodo.workflow_locks import remove_stale

    remove_stale(".")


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
