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
  cell_start_views: 63    # cell scenes of the test instances through the method's first look (metrics.json cell_start)
baselines:              # kPAM's (and DON's) training data and nets (rules baseline_data, train_kpam, eval_kpam, train_don, eval_don)
  placements_per_instance: 2   # rest poses per training instance, each scanned from 91 camera poses
  ring_azimuths: 10
  eval_views: 63               # cell scenes of the test instances: each keypoint net's own accuracy
oracle:
  episodes: 20        # seeded episodes per setting of the privileged oracle (rule oracle)
  settings:
    - {task: gear_insertion, tolerance_mm: 0.1}
    - {task: gear_insertion, tolerance_mm: 0.5}
    - {task: gear_insertion, tolerance_mm: 5.0}   # 3 mm where the gear's bore is too small for 5
    - {task: battery_standing}
    - {task: battery_assembly}
    - {task: gear_insertion, tolerance_mm: 0.1, obstacle: true}   # the wall of the paper's Fig. 5d
    - {task: gear_insertion, tolerance_mm: 0.5, obstacle: true}
    - {task: gear_insertion, tolerance_mm: 5.0, obstacle: true}
    - {task: battery_standing, obstacle: true}
    - {task: battery_assembly, obstacle: true}
demo_clearance_mm: 0.5   # the demo gear's shaft (the paper demonstrates at 0.5 mm)
demos:                   # one demonstration per task and strategy (rules record_demo, parse_demo, score_demo)
  - {task: gear_insertion, strategy: human_naive}
  - {task: gear_insertion, strategy: human_pivot}
  - {task: gear_insertion, strategy: teleop_naive}
  - {task: battery_standing, strategy: human_naive}
  - {task: battery_assembly, strategy: human_naive}
trials:                  # the paper's methods on every test instance (rules trials, tables)
  methods: [ours, ours_no_tracking, kpam, kpam_bc, kpam2, kpam2_bc, don, don_bc]
  trials_per_setting: 5  # seeded placements per (task, tolerance, layout, instance), the same for every method
  demo_strategy: human_naive   # which parsed demo of each task the methods imitate
  settings:
    - {task: gear_insertion, tolerance_mm: 0.1}
    - {task: gear_insertion, tolerance_mm: 0.5}
    - {task: gear_insertion, tolerance_mm: 5.0}
    - {task: battery_standing}
    - {task: battery_assembly}
    - {task: gear_insertion, tolerance_mm: 0.5, obstacle: true, methods: [ours]}   # Fig. 5d
    - {task: battery_assembly, obstacle: true, methods: [ours]}
# The paper's Fig. 5(b) and the ablations (rule trials under trials/<name>/, then tables): each
# study is the grid again with one change. The defaults they are compared with are the paper
# study's (the settings above). Upstream artifacts are reused where a study does not change them:
# only a `nunocs` override trains a net again, only a `record` one records the demos again, and only
# a `record`, `parse` or `nunocs` one parses them again.
studies:
  - {name: demo_human_pivot, kind: strategy, demo_strategy: human_pivot, methods: [ours],
     settings: [{task: gear_insertion, tolerance_mm: 0.5}]}
  - {name: demo_teleop_naive, kind: strategy, demo_strategy: teleop_naive, methods: [ours],
     settings: [{task: gear_insertion, tolerance_mm: 0.5}]}
  - {name: no_attention, kind: ablation, parse: [anchor=origin], methods: [ours],
     settings: &ablation_settings [{task: gear_insertion, tolerance_mm: 0.5}, {task: battery_assembly}]}
  - {name: nunocs_regression, kind: ablation, nunocs: [nunocs.head=regression], methods: [ours],
     settings: *ablation_settings}
  - {name: no_symmetric_loss, kind: ablation, nunocs: [nunocs.symmetric_loss=false], methods: [ours],
     settings: *ablation_settings}
  - {name: subgoal_1mm, kind: ablation, parse: [discretisation_mm=1], methods: [ours], settings: *ablation_settings}
  - {name: subgoal_5mm, kind: ablation, parse: [discretisation_mm=5], methods: [ours], settings: *ablation_settings}
  - {name: keypose_2cm, kind: ablation, parse: [keypose_distance_m=0.02], methods: [ours],
     settings: *ablation_settings}
  - {name: keypose_10cm, kind: ablation, parse: [keypose_distance_m=0.1], methods: [ours],
     settings: *ablation_settings}
  - {name: disturbance, kind: disturbance, trials: [disturbance.enabled=true], methods: [ours, ours_no_tracking],
     settings: *ablation_settings}   # Fig. 5(e)
  - {name: depth_noise_x3, kind: ablation, trials: [camera.depth_noise_sigma_m=0.0006], methods: [ours],
     settings: *ablation_settings}
  # The gear demo on its 0.1 mm shaft instead of the paper's 0.5 mm: the 0.5 mm one's path holds
  # 0.25 mm of the shaft's play, which CatBC replays (docs/trials.md, "the demo's own play").
  - {name: demo_shaft_0p1mm, kind: ablation, record: [clearance_mm=0.1], methods: [ours],
     settings: [{task: gear_insertion, tolerance_mm: 0.1}, {task: gear_insertion, tolerance_mm: 0.5},
                {task: gear_insertion, tolerance_mm: 5.0}]}
