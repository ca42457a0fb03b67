# The full reproduction: `snakemake --cores 2`.
results_dir: results
seed: 0
profile: cpu
camera: raycast
categories: [gear, battery]
assets:
  generator_count: 0
nunocs:
  samples: 8000        # synthetic training samples per category
  eval_samples: 400    # views of held-out test instances in fresh scenes
