# SLURM: `pip install -e '.[cluster]'`, then `snakemake --profile workflow/profiles/slurm`.
# Uses snakemake-executor-plugin-slurm. Each job runs `yodo <stage>` from the same shared
# filesystem checkout and venv. Every rule asks for its own threads, mem_mb and runtime
# (workflow/rules/); set your account and partition below. profiles/default/ applies too.
executor: slurm
jobs: 100
latency-wait: 60
default-resources:
  slurm_account: "your_account"
  slurm_partition: "your_partition"
# Net training asks for `gpu` (--gpus) under `profile: paper` or with `training_gpus`: send those
# rules to a GPU partition.
# set-resources:
#   train_nunocs:
#     slurm_partition: "your_gpu_partition"
#   study_train_nunocs:
#     slurm_partition: "your_gpu_partition"
#   train_kpam:
#     slurm_partition: "your_gpu_partition"
#   train_don:
#     slurm_partition: "your_gpu_partition"
# A trial job takes minutes at the default trials_per_setting: four to a SLURM job (4 cores, the
# sum of their memory, the longest runtime). Set 1 when each job runs many trials.
group-components:
  trials: 4
