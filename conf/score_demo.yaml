# `yodo score-demo demo_dir=results/demos/<task>/<strategy>`: the parse against the demo's
# ground truth (scoring only) -> parse_metrics.json.
defaults:
  - score_demo_schema
  - _self_

out: ${demo_dir}/parse_metrics.json

hydra:
  run:
    dir: ${demo_dir}/.hydra_run_score
  output_subdir: config
  job:
    name: score_demo
    chdir: false
