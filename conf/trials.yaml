# `yodo trials method=<ours|ours_no_tracking> task=<t> [tolerance_mm=0.5] instance=<test instance> trials=5 seed=0`:
# one setting's seeded trials of one method on one test instance, one JSON line per trial.
defaults:
  - trials_schema
  - _self_

demo: results/demos/${task}/human_naive/parsed.npz
out: results/trials/${method}/${task}/${yodo.if:${tolerance_mm},${tolerance_mm},none}_${yodo.if:${obstacle},wall,open}/${instance}.jsonl

hydra:
  run:
    dir: results/trials/.hydra_run/${method}_${task}_${instance}
  output_subdir: config
  job:
    name: trials
    chdir: false
