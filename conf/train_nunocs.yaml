# `yodo train-nunocs category=<gear|battery> nunocs=<smoke|cpu|paper> [nunocs.epochs=5 ...]`:
# train the NUNOCS Net of a category on its datagen shards.
defaults:
  - train_nunocs_schema
  - category: gear
  - nunocs: cpu
  - _self_

seed: 0
data_dir: results/nunocs/${category.name}/data_train   # manifest.json + shard_NNNNN.npz (rule datagen, split=train)
assets_dir: results/assets/${category.name}              # manifest.json (rule assets): symmetry.flip per instance
out_dir: results/nunocs/${category.name}         # model.pt + train_log.json
progress: true

hydra:
  run:
    dir: ${out_dir}/.hydra_run   # pinned inside the stage's output; rules pin it the same way
  output_subdir: config
  job:
    name: train_nunocs
    chdir: false
