# `yodo train-don category=<gear|battery> don_net=<smoke|cpu|paper>`: train a category's DON
# descriptor net on its scans (rule baseline_data).
defaults:
  - train_don_schema
  - category: gear
  - don_net: cpu
  - _self_

seed: 0
data_dir: results/baselines/data/${category.name}   # manifest.json + shards (rule baseline_data)
assets_dir: results/assets/${category.name}   # the instances' bounds and symmetry
out_dir: results/baselines/don/${category.name}   # model.pt + train_log.json

hydra:
  run:
    dir: ${out_dir}/.hydra_run
  output_subdir: config
  job:
    name: train_don
    chdir: false
