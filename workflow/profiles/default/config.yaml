# Local runs: `snakemake --profile workflow/profiles/default` (same as the Makefile's defaults).
cores: 2
printshellcmds: true
rerun-incomplete: true
keep-going: false
show-failed-logs: true
