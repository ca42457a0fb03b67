# `yodo runtimes benchmarks_dir=results/benchmarks out_dir=results/paper`: per-rule running time.
defaults:
  - runtimes_schema
  - _self_

hydra:
  run:
    dir: ${out_dir}/.hydra_run_runtimes
  output_subdir: config
  job:
    name: runtimes
    chdir: false
