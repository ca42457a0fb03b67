# CI-sized end-to-end run: `snakemake --cores 2 --configfile conf/pipeline/smoke.yaml`.
# Writes under results/smoke so it never clobbers the full reproduction.
results_dir: results/smoke
seed: 0
profile: smoke
camera: raycast
categories: [gear, battery]
assets:
  generator_count: 0
nunocs:
  samples: 60        # synthetic training samples per category
  eval_samples: 20    # views of held-out test instances in fresh scenes
  cell_start_views: 2    # cell scenes of the test instances through the method's first look (metrics.json cell_start)
baselines:
  placements_per_instance: 1
  ring_azimuths: 1   # 10 views per placement: the cell's and one per ring
  eval_views: 2
oracle:
  episodes: 1        # seeded episodes per setting of the privileged oracle (rule oracle)
  settings:   # one per task, the gear's at the paper's tightest fit and across the wall (Fig. 5d)
    - {task: gear_insertion, tolerance_mm: 0.1, obstacle: true}
    - {task: battery_standing}
    - {task: battery_assembly}
demo_clearance_mm: 0.5
demos:
  - {task: gear_insertion, strategy: human_naive}
  - {task: battery_standing, strategy: human_naive}
  - {task: battery_assembly, strategy: human_naive}
trials:
  methods: [ours]
  trials_per_setting: 1
  demo_strategy: human_naive
  instances: {gear: [gear3], battery: [battery3]}
  settings:   # each baseline net once, and each of the two ways a baseline runs (with and without the demo)
    - {task: gear_insertion, tolerance_mm: 5.0, methods: [ours, kpam, don_bc]}
    - {task: battery_standing, methods: [ours, kpam2_bc]}
    - {task: battery_assembly}
studies:   # ones that override the trials; the ones that retrain or parse again are in the dry runs' DAG
  - {name: disturbance, kind: disturbance, trials: [disturbance.enabled=true, camera.depth_noise_sigma_m=0.0006],
     methods: [ours], settings: [{task: gear_insertion, tolerance_mm: 5.0}]}
  # Seeded faults: about one trial in two raises inside the simulation; the job still finishes.
  - {name: faults, kind: fault, trials: [fault.one_in=2, trials=3], methods: [ours],
     settings: [{task: battery_standing}]}
