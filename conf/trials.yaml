# `yodo trials method=<m> task=<t> [tolerance_mm=0.5] instance=<test instance> trials=5 seed=0`:
# one setting's seeded trials of one method on one test instance (or 'instances=[a,b]' with an
# explicit out=, as the pipeline runs them), one JSON line per trial.
defaults:
  - trials_schema
  - _self_

demo: results/demos/${task}/human_naive/parsed.npz
out: results/trials/${study}/${method}/${task}/${yodo.if:${tolerance_mm},${tolerance_mm},none}_${yodo.if:${obstacle},wall,open}/${yodo.if:${instance},${instance},instances}.jsonl

hydra:
  run:
    dir: results/trials/.hydra_run/${study}_${method}_${task}_${yodo.if:${instance},${instance},instances}
  output_subdir: config
  job:
    name: trials
    chdir: false
