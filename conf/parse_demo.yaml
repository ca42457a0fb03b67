# `yodo parse-demo demo_dir=results/demos/<task>/<strategy>`: the video -> the receptacle-frame
# trajectory (keypose, sub-goals, attention anchors). Never reads the demo's ground truth.
defaults:
  - parse_demo_schema
  - _self_

hydra:
  run:
    dir: ${demo_dir}/.hydra_run_parse
  output_subdir: config
  job:
    name: parse_demo
    chdir: false
