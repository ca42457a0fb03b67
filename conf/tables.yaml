# `yodo tables 'inputs=[<records>.jsonl,...]' out_dir=results/tables`: the trial tables from records.
defaults:
  - tables_schema
  - _self_

hydra:
  run:
    dir: ${out_dir}/.hydra_run
  output_subdir: config
  job:
    name: tables
    chdir: false
