# `yodo don-keypoints demo_dir=results/demos/gear_insertion/human_naive checkpoint=results/baselines/don/gear/model.pt out=results/baselines/don/keypoints/gear_insertion.json`:
# the task's semantic keypoints given once on the demo object, in the demo's first frame.
defaults:
  - don_keypoints_schema
  - _self_

demo_dir: ???
checkpoint: ???
assets_dir: results/assets
out: ???

hydra:
  run:
    dir: results/baselines/.hydra_run_don_keypoints
  output_subdir: config
  job:
    name: don_keypoints
    chdir: false
