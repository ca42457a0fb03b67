# `yodo oracle-summary 'inputs=[a.json,b.json]'`: one table of the oracle's settings.
defaults:
  - oracle_summary_schema
  - _self_

out: results/oracle/summary.json

hydra:
  run:
    dir: results/oracle/.hydra_run/summary
  output_subdir: config
  job:
    name: oracle_summary
    chdir: false
