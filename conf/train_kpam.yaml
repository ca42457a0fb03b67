# `yodo train-kpam category=<gear|battery> variant=<kpam|kpam2> kpam_net=<smoke|cpu|paper>`:
# train a category's keypoint net (kPAM; kPAM 2.0 adds the keypoints' orientations) on its scans.
defaults:
  - train_kpam_schema
  - category: gear
  - kpam_net: cpu
  - _self_

variant: kpam
seed: 0
data_dir: results/baselines/data/${category.name}   # manifest.json + shards (rule baseline_data)
out_dir: results/baselines/${variant}/${category.name}   # model.pt + train_log.json
progress: true

hydra:
  run:
    dir: ${out_dir}/.hydra_run
  output_subdir: config
  job:
    name: train_kpam
    chdir: false
