# `yodo assets category=<gear|battery>`: build a category's meshes, collision parts and receptacles.
defaults:
  - assets_schema
  - category: gear
  - _self_

out_dir: results/assets/${yodo.if:${custom},custom/,''}${category.name}

hydra:
  run:
    dir: ${yodo.beside:${out_dir},.hydra_run}   # beside the output, which appears only whole; rules pin it the same way
  output_subdir: config
  job:
    name: assets
    chdir: false
