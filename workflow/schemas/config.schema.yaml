$schema: "https://json-schema.org/draft/2020-12/schema"
description: yodo pipeline config (conf/pipeline/*.yaml)
type: object
additionalProperties: false
properties:
  results_dir:
    type: string
    description: where every artifact goes
  seed:
    type: integer
    minimum: 0
    description: the seed every seeded stage derives its own from
  profile:
    type: string
    enum: [smoke, cpu, paper]
    description: compute profile of the learning stages (smoke = seconds, cpu = these 2-core machines, paper = GPU/cluster)
  training_gpus:
    type: integer
    minimum: 0
    description: >-
      GPUs each net-training job asks a cluster for (rules train_nunocs, study_train_nunocs,
      train_kpam, train_don; the executors' resource `gpu`); default 1 under the paper profile,
      else 0. Local runs are not limited by it.
  camera:
    type: string
    enum: [raycast, sapien]
    description: camera backend (raycast = CPU Open3D; sapien = needs a Vulkan device)
  categories:
    type: array
    items:
      type: string
      enum: [gear, battery]
    minItems: 1
    uniqueItems: true
  assets:
    type: object
    additionalProperties: false
    properties:
      generator_count:
        type: integer
        minimum: 0
        description: seeded random training instances added per category
    required: [generator_count]
  nunocs:
    type: object
    additionalProperties: false
    properties:
      samples:
        type: integer
        minimum: 1
        description: synthetic training samples per category (rule datagen)
      eval_samples:
        type: integer
        minimum: 1
        description: held-out test-instance views per category (rule datagen_eval)
      cell_start_views:
        type: integer
        minimum: 0
        description: seeded cell scenes of the test instances seen through the method's first look (rule eval_nunocs, metrics.json cell_start)
    required: [samples, eval_samples, cell_start_views]
  baselines:
    type: object
    additionalProperties: false
    description: the baselines' training data, nets and their own accuracy (rules baseline_data, train_kpam, eval_kpam, train_don, don_keypoints, eval_don)
    properties:
      placements_per_instance:
        type: integer
        minimum: 1
        description: seeded rest poses per training instance, each scanned from the whole camera trajectory
      ring_azimuths:
        type: integer
        minimum: 1
        description: camera poses per ring of the scanning trajectory (3 distances x 3 elevations), plus the cell's view
      eval_views:
        type: integer
        minimum: 1
        description: cell scenes of the test instances on which each keypoint net reports its accuracy
    required: [placements_per_instance, ring_azimuths, eval_views]
  oracle:
    type: object
    additionalProperties: false
    properties:
      episodes:
        type: integer
        minimum: 1
        description: seeded episodes per task setting of the privileged oracle
      settings:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          properties:
            task:
              type: string
              enum: [gear_insertion, battery_standing, battery_assembly]
            tolerance_mm:
              type: number
              exclusiveMinimum: 0
              description: gear insertion only, the shaft's diametral clearance
            obstacle:
              type: boolean
              description: the variant with a wall between the object and the receptacle (Fig. 5d)
          required: [task]
    required: [episodes, settings]
  demo_clearance_mm:
    type: number
    exclusiveMinimum: 0
    description: the diametral clearance of the demo gear's shaft, mm
  demos:
    type: array
    minItems: 1
    description: the demonstrations to record and parse, one per task and strategy
    items:
      type: object
      additionalProperties: false
      properties:
        task:
          type: string
          enum: [gear_insertion, battery_standing, battery_assembly]
        strategy:
          type: string
          enum: [human_naive, human_pivot, teleop_naive]
        instance:
          type: string
          description: the demo object, a TRAINING instance (default a seeded pick of the train split)
      required: [task, strategy]
  trials:
    type: object
    additionalProperties: false
    description: the paper's methods on the test instances (rules trials, tables)
    properties:
      methods:
        $ref: "#/$defs/methods"
      trials_per_setting:
        type: integer
        minimum: 1
        description: seeded placements per (task, tolerance, layout, instance), the same for every method and study
      demo_strategy:
        type: string
        enum: [human_naive, human_pivot, teleop_naive]
        description: which parsed demo of each task the methods imitate (it must be in demos)
      instances:
        type: object
        additionalProperties: false
        description: per category, the test instances to run (default all of conf/category/<name>.yaml)
        properties:
          gear: {type: array, items: {type: string}, minItems: 1}
          battery: {type: array, items: {type: string}, minItems: 1}
      settings:
        $ref: "#/$defs/settings"
    required: [methods, trials_per_setting, demo_strategy, settings]
  studies:
    type: array
    description: >-
      Fig. 5(b), the ablations and the disturbance study: the trials' grid again, each with one
      change (overrides of the stages upstream of the trials, or of the trials). A study's records
      go to trials/<name>/; the grid of Tables I-III is the study "paper".
    items:
      type: object
      additionalProperties: false
      properties:
        name:
          type: string
          pattern: "^[a-z][a-z0-9_]*$"
          not: {const: paper}
        kind:
          type: string
          enum: [strategy, ablation, disturbance, fault]
          description: >-
            strategy = Fig. 5(b), ablation = the ablation table, disturbance = Fig. 5(e),
            fault = a reliability check (trials.fault.one_in): in no table, its trials that
            raised listed with the others
        demo_strategy:
          type: string
          enum: [human_naive, human_pivot, teleop_naive]
          description: the demo the study imitates (default trials.demo_strategy; it must be in demos)
        record:
          $ref: "#/$defs/overrides"
          description: >-
            overrides of `yodo record-demo` (clearance_mm=0.1: the demo on another shaft); the
            study records its demo videos again, the same demonstrator and seed, and parses them
        nunocs:
          $ref: "#/$defs/overrides"
          description: overrides of `yodo train-nunocs`; the study trains a NUNOCS Net of its own and parses its demos with it
        parse:
          $ref: "#/$defs/overrides"
          description: overrides of `yodo parse-demo`; the study parses the demo video again
        trials:
          $ref: "#/$defs/overrides"
          description: overrides of `yodo trials`
        methods:
          $ref: "#/$defs/methods"
        settings:
          $ref: "#/$defs/settings"
      required: [name, kind, methods, settings]
required: [results_dir, seed, profile, camera, categories, assets, nunocs, baselines, oracle, demo_clearance_mm, demos, trials]
$defs:
  methods:
    type: array
    minItems: 1
    uniqueItems: true
    items:
      type: string
      enum: [ours, ours_no_tracking, kpam, kpam_bc, kpam2, kpam2_bc, don, don_bc]
  overrides:
    type: array
    items:
      type: string
      pattern: "^[A-Za-z_][A-Za-z0-9_.]*=[^'\\s]+$"
      description: one Hydra override, key=value, no spaces or quotes
  settings:
    type: array
    minItems: 1
    items:
      type: object
      additionalProperties: false
      properties:
        task:
          type: string
          enum: [gear_insertion, battery_standing, battery_assembly]
        tolerance_mm:
          type: number
          exclusiveMinimum: 0
        obstacle:
          type: boolean
        methods:
          $ref: "#/$defs/methods"
          description: the setting's methods (default the study's, or trials.methods)
      required: [task]
