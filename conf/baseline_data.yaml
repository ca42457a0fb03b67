# `yodo baseline-data category=<gear|battery>`: the baselines' training scans (kPAM, DON) of the
# category's TRAINING instances on the table, from a fixed camera trajectory, keypoints labelled
# once per placement (yodo/datagen/scan.py documents the shards).
defaults:
  - baseline_data_schema
  - category: gear
  - _self_

assets_dir: results/assets/${category.name}
out_dir: results/baselines/data/${category.name}

hydra:
  run:
    dir: ${yodo.beside:${out_dir},.hydra_run}   # beside the output, which appears only whole; rules pin it the same way
  output_subdir: config
  job:
    name: baseline_data
    chdir: false
