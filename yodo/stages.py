"""The registry of pipeline stages (`yodo <stage>`) and benchmarks (`yodo bench <name>`).

Entries name their modules as strings so `yodo --help` stays fast and a stage pulls in only what
it needs.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    name: str
    help: str
    config_name: str  # conf/<config_name>.yaml
    schema: str  # "module:DataclassName", registered as <config_name>_schema
    run: str  # "module:function" taking the validated dataclass config
    validate: str  # "module:function" raising ConfigError
    # Pinned to one core before anything loads Open3D (yodo.cores): the same results every run.
    one_core: bool = False


STAGES: dict[str, Stage] = {
    s.name: s
    for s in [
        Stage("assets", "build a category's meshes, convex collision parts and receptacles",
              "assets", "yodo.assets.config:AssetsConfig", "yodo.assets.build:run_stage",
              "yodo.assets.config:validate"),
        Stage("datagen", "synthetic NUNOCS samples: scaled training objects dropped in SAPIEN, seen by the camera",
              "datagen", "yodo.datagen.config:DatagenConfig", "yodo.datagen.stage:run_stage",
              "yodo.datagen.config:validate"),
        Stage("train-nunocs", "train a category's NUNOCS Net on its datagen shards (model.pt, train_log.json)",
              "train_nunocs", "yodo.nunocs.configuration_nunocs:TrainNunocsConfig", "yodo.nunocs.train:run_stage",
              "yodo.nunocs.configuration_nunocs:validate"),
        Stage("eval-nunocs", "NUNOCS 9D pose accuracy on held-out test instances in fresh scenes (metrics.json)",
              "eval_nunocs", "yodo.nunocs.evaluate:EvalNunocsConfig", "yodo.sim.cell_start:run_eval_stage",
              "yodo.nunocs.evaluate:validate"),
        Stage("oracle", "privileged ORACLE episodes of one task setting (ground truth; proves the task solvable)",
              "oracle", "yodo.sim.oracle_stage:OracleStageConfig", "yodo.sim.oracle_stage:run_stage",
              "yodo.sim.oracle_stage:validate"),
        Stage("oracle-summary", "gather the oracle's settings into results/oracle/summary.json",
              "oracle_summary", "yodo.sim.oracle_stage:OracleSummaryConfig", "yodo.sim.oracle_stage:summarize",
              "yodo.sim.oracle_stage:validate_summary"),
        Stage("record-demo", "one demonstration video of a training object (human hand or teleoperated robot), ground truth apart",
              "record_demo", "yodo.sim.demonstrator.record:RecordDemoConfig", "yodo.sim.demonstrator.record:run_stage",
              "yodo.sim.demonstrator.record:validate"),
        Stage("parse-demo", "a demo video -> receptacle-frame trajectory: keypose, sub-goals, attention anchors (parsed.npz, parse.png)",
              "parse_demo", "yodo.demo.parse:ParseDemoConfig", "yodo.demo.parse:run_stage",
              "yodo.demo.parse:validate", one_core=True),
        Stage("score-demo", "a parse against the demo's ground truth (parse_metrics.json; scoring only)",
              "score_demo", "yodo.sim.demonstrator.score:ScoreDemoConfig", "yodo.sim.demonstrator.score:run_stage",
              "yodo.sim.demonstrator.score:validate"),
        Stage("trials", "one setting's seeded trials of a method (yodo.trials.methods) on one test instance (JSON lines)",
              "trials", "yodo.trials.runner:TrialsConfig", "yodo.trials.runner:run_stage",
              "yodo.trials.runner:validate", one_core=True),
        Stage("baseline-data", "the baselines' training data: scans of training objects on the table from a fixed camera trajectory, keypoint labels (shards)",
              "baseline_data", "yodo.datagen.scan:ScanConfig", "yodo.datagen.scan:run_stage",
              "yodo.datagen.scan:validate"),
        Stage("train-kpam", "train a category's kPAM or kPAM 2.0 keypoint net on its scans; keypoint accuracy on test instances in cell scenes (model.pt, metrics.json)",
              "train_kpam", "yodo.baselines.kpam.configuration_kpam:TrainKpamConfig", "yodo.baselines.kpam.train:run_stage",
              "yodo.baselines.kpam.configuration_kpam:validate", one_core=True),
        Stage("eval-kpam", "a keypoint net's accuracy on test instances in fresh cell scenes, at the static camera's view (metrics.json)",
              "eval_kpam", "yodo.sim.cell_keypoints:EvalKpamConfig", "yodo.sim.cell_keypoints:run_stage",
              "yodo.sim.cell_keypoints:validate", one_core=True),
        Stage("train-don", "train a category's DON descriptor net on its scans, pixelwise contrastive loss (model.pt, train_log.json)",
              "train_don", "yodo.baselines.don.configuration_don:TrainDonConfig", "yodo.baselines.don.train:run_stage",
              "yodo.baselines.don.configuration_don:validate", one_core=True),
        Stage("don-keypoints", "the task's semantic keypoints given once on the demo object in the demo's first frame, as DON's descriptors (keypoints.json)",
              "don_keypoints", "yodo.datagen.don_keypoints:DonKeypointsConfig", "yodo.datagen.don_keypoints:run_stage",
              "yodo.datagen.don_keypoints:validate", one_core=True),
        Stage("eval-don", "DON's correspondence accuracy: each task's demo keypoints matched on test instances in fresh cell scenes (metrics.json)",
              "eval_don", "yodo.sim.cell_keypoints:EvalDonConfig", "yodo.sim.cell_keypoints:run_don_stage",
              "yodo.sim.cell_keypoints:validate_don", one_core=True),
        Stage("tables", "the trial tables from trial records: results/tables/trials.{md,csv}, and the paper's Tables I-III with intervals and the paper's figures in results/paper/",
              "tables", "yodo.trials.tables:TablesConfig", "yodo.trials.tables:run_stage",
              "yodo.trials.tables:validate"),
        Stage("runtimes", "the running time per rule of a pipeline run, from its benchmark: files: results/paper/runtimes.{csv,md}",
              "runtimes", "yodo.report.runtimes:RuntimesConfig", "yodo.report.runtimes:run_stage",
              "yodo.report.runtimes:validate"),
    ]
}

BENCHES: dict[str, tuple[str, str]] = {
    "assets": ("yodo.bench.assets:run", "time generating both categories with their receptacles"),
    "camera": ("yodo.bench.camera:run", "ray-casting camera ms per 640x480 gray+depth frame, one core"),
    "tracker": ("yodo.bench.tracker:run", "model-free 6-DoF tracker: suite=synthetic sequences, suite=cell oracle episodes"),
    "nunocs": ("yodo.bench.nunocs:run", "datagen samples/s, NUNOCS training samples/s and inference ms"),
    "sim": ("yodo.bench.sim:run", "real-time factor of the full cell (oracle episodes) and RRT* plan time, one core"),
    "receptacle": ("yodo.bench.receptacle:run", "receptacle pose from one depth image of the cell scene: mm and deg errors"),
    "demo": ("yodo.bench.demo:run", "demo recording (wall s per simulated s) and parsing (ms per frame), one core"),
    "trials": ("yodo.bench.trials:run", "trials of a method in the cell, one core: wall s per trial (median, p90) and per phase"),
    "kpam": ("yodo.bench.kpam:run", "kPAM keypoint nets on cell scenes (mm, swapped ends, ms per frame) and the goal solver's ms"),
    "don": ("yodo.bench.don:run", "DON descriptor nets on cell scenes: matched keypoints' mm and px error, within 5 mm, ms per frame"),
    "envs": ("yodo.bench.envs:run", "the task envs through the gym API: control steps/s per observation mode and controller, one core"),
    "planner": ("yodo.bench.planner:run", "joint-space RRT*-family plan time and success around a wall, collision-check us, IK ms"),
}


def resolve(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)
