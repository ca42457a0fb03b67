# `yodo datagen category=<gear|battery>`: synthetic NUNOCS samples (paper appendix).
defaults:
  - datagen_schema
  - category: gear
  - _self_

assets_dir: results/assets/${category.name}
out_dir: results/nunocs/${category.name}/data_${split}

hydra:
  run:
    dir: ${yodo.beside:${out_dir},.hydra_run}   # beside the output, which appears only whole; rules pin it the same way
  output_subdir: config
  job:
    name: datagen
    chdir: false
