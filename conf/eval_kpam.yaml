# `yodo eval-kpam checkpoint=results/baselines/kpam/gear/model.pt out=results/baselines/kpam/gear/metrics.json`:
# the keypoint net's accuracy on held-out test instances in fresh cell scenes, at the static
# camera's view.
defaults:
  - eval_kpam_schema
  - _self_

checkpoint: ???
assets_dir: results/assets
views: 63
seed: 0
out: ???

hydra:
  run:
    dir: results/baselines/.hydra_run_eval
  output_subdir: config
  job:
    name: eval_kpam
    chdir: false
