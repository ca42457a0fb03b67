# SLURM: `pip install -e '.[cluster]'`, then `snakemake --profile workflow/profiles/slurm`.
# Uses snakemake-executor-plugin-slurm. Set your account and partition below (or per rule with
# `resources:`). Each job runs `yodo <stage>` from the same shared filesystem checkout and venv.
executor: slurm
jobs: 100
latency-wait: 60
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
default-resources:
  slurm_account: "your_account"
  slurm_partition: "your_partition"
  runtime: 120          # minutes
  mem_mb: 8000
  cpus_per_task: 2
set-resources:
  # Paper-scale NUNOCS training wants a GPU: uncomment once that rule exists on your cluster.
  # train_nunocs:
  #   slurm_extra: "'--gres=gpu:1'"
  #   runtime: 720
