# `yodo record-demo task=<gear_insertion|battery_standing|battery_assembly> strategy=<human_naive|human_pivot|teleop_naive> [instance=<training instance>] seed=0`:
# one demonstration video of a TRAINING object in the open cell; ground truth in a file apart.
defaults:
  - record_demo_schema
  - _self_

out_dir: results/demos/${task}/${strategy}

hydra:
  run:
    dir: ${out_dir}/.hydra_run_record
  output_subdir: config
  job:
    name: record_demo
    chdir: false
