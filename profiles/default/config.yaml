# The workflow profile: Snakemake reads profiles/default/ next to the Snakefile on every run, a
# cluster one (--profile workflow/profiles/slurm) included, and its keys win over that profile's.
# So only what suits every executor goes here: no `cores`, which on a cluster would cap the whole
# run at that many cores (pass --cores locally). Skip it with `--workflow-profile none`.
printshellcmds: true
rerun-incomplete: true
show-failed-logs: true
