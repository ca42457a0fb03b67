# `yodo oracle task=<gear_insertion|battery_standing|battery_assembly> [tolerance_mm=0.1] episodes=20`:
# the privileged ORACLE on one task setting (ground truth; proves the task solvable, never a method).
defaults:
  - oracle_schema
  - _self_

out: results/oracle/settings/${task}_${yodo.if:${tolerance_mm},${tolerance_mm},none}_${yodo.if:${obstacle},wall,open}.json

hydra:
  run:
    dir: results/oracle/.hydra_run/${task}_${tolerance_mm}
  output_subdir: config
  job:
    name: oracle
    chdir: false
