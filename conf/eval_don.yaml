# `yodo eval-don checkpoint=results/baselines/don/gear/model.pt 'references=[results/baselines/don/keypoints/gear_insertion.json]' out=results/baselines/don/gear/metrics.json`:
# DON's correspondence accuracy on held-out test instances in fresh cell scenes, at the static
# camera's view: each task's demo keypoints found by their nearest descriptors.
defaults:
  - eval_don_schema
  - _self_

checkpoint: ???
references: ???
assets_dir: results/assets
views: 63
seed: 0
out: ???

hydra:
  run:
    dir: results/baselines/.hydra_run_eval_don
  output_subdir: config
  job:
    name: eval_don
    chdir: false
