# The full reproduction: `snakemake --cores 2`.
results_dir: results
seed: 0
profile: cpu
camera: raycast
categories: [gear, battery]
assets:
  generator_count: 0
