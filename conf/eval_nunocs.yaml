# `yodo eval-nunocs category=<gear|battery>`: NUNOCS 9D pose accuracy on held-out test instances.
defaults:
  - eval_nunocs_schema
  - category: gear
  - _self_

checkpoint: results/nunocs/${category.name}/model.pt
data_dir: results/nunocs/${category.name}/data_test
assets_dir: results/assets/${category.name}
out: results/nunocs/${category.name}/metrics.json

hydra:
  run:
    dir: results/nunocs/${category.name}/.hydra_run_eval
  output_subdir: config
  job:
    name: eval_nunocs
    chdir: false
