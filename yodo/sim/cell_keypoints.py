"""The keypoint nets' own accuracy where their methods meet them: held-out test instances in
fresh cell scenes, at the static camera's view (``yodo eval-kpam``, rule ``eval_kpam``).

Each view is a task env's reset (the robot at home, receptacle and object placed as the trials
place them; the same scenes as NUNOCS's ``cell_start``, ``yodo.sim.cell_start.cell_scenes``), segmented by the policy's own first look
(``yodo.policy.observe.segment_start``), then the net. Against the keypoints of the true pose
(``yodo.baselines.keypoints.ordered``; ground truth, for scoring only), ``metrics.json`` has:
- ``keypoint_err_mm_median`` / ``_p90`` over every keypoint of every view, and per keypoint;
- ``pair_axis_err_deg_median``: the axis through the two keypoints against the true axis;
- ``axis_err_deg_median`` (kPAM 2.0): its predicted orientations against the true axis;
- ``swapped_fraction``: views of instances with an up whose two keypoints came out swapped;
- ``n_test_views``, ``failures`` (no object segmented), ``detect_ms_median``, ``per_instance``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import MISSING

from yodo.errors import YodoError, require
from yodo.io import atomic_write_json

log = logging.getLogger("yodo.baselines.eval")


@dataclass
class EvalKpamConfig:
    checkpoint: str = MISSING  # model.pt of rule train_kpam
    assets_dir: str = "results/assets"  # the folder of every category's assets
    views: int = 63  # cell scenes, the test instances in turn
    seed: int = 0
    out: str = MISSING  # metrics.json


def validate(cfg: EvalKpamConfig) -> None:
    require(cfg.views >= 1, "views", f"must be >= 1, got {cfg.views}")


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0))
    return float(np.degrees(np.arccos(c)))


def keypoint_metrics(model, assets_root: str | Path, views: int, seed: int = 0) -> dict:
    from yodo.baselines.keypoints import flip_symmetric, ordered
    from yodo.baselines.kpam.detect import detect
    from yodo.perception.robot_mask import RobotMasker
    from yodo.policy.observe import segment_start
    from yodo.sim.cell_start import cell_scenes

    tests, scenes = cell_scenes(assets_root, model.category, views, seed)
    masker = RobotMasker(None)
    rows = []
    for env, name in scenes:
        try:
            frame, seg = segment_start(env.observe(), env.background_depth(), masker)
            t0 = time.perf_counter()
            det = detect(model, frame, seg.mask)
            ms = (time.perf_counter() - t0) * 1e3
        except YodoError as e:
            rows.append(dict(instance=name, failed=str(e)))
            continue
        inst = env.episode.instance
        true_pts, true_axes = ordered(inst, env.object_pose)
        err = np.linalg.norm(det.points_world - true_pts, axis=1) * 1e3
        pair = det.points_world[1] - det.points_world[0]
        row = dict(instance=name, err_mm=err.tolist(), ms=ms,
                   pair_axis_err_deg=_angle_deg(pair, true_axes[0]),
                   swapped=bool(not flip_symmetric(inst) and pair @ true_axes[0] < 0),
                   up=not flip_symmetric(inst))
        if det.axes_world is not None:
            row["axis_err_deg"] = float(np.mean([_angle_deg(a, b) for a, b in zip(det.axes_world, true_axes)]))
        rows.append(row)
    ok = [r for r in rows if "failed" not in r]
    out = dict(category=model.category, variant=model.variant, keypoints=list(model.keypoints),
               n_test_views=len(ok), failures=len(rows) - len(ok))
    if ok:
        errs = np.array([r["err_mm"] for r in ok])
        out.update(keypoint_err_mm_median=float(np.median(errs)),
                   keypoint_err_mm_p90=float(np.percentile(errs, 90)),
                   per_keypoint={n: dict(err_mm_median=float(np.median(errs[:, i])),
                                         err_mm_p90=float(np.percentile(errs[:, i], 90)))
                                 for i, n in enumerate(model.keypoints)},
                   pair_axis_err_deg_median=float(np.median([r["pair_axis_err_deg"] for r in ok])),
                   detect_ms_median=float(np.median([r["ms"] for r in ok])))
        up = [r for r in ok if r["up"]]
        out["swapped_fraction"] = float(np.mean([r["swapped"] for r in up])) if up else 0.0
        if "axis_err_deg" in ok[0]:
            out["axis_err_deg_median"] = float(np.median([r["axis_err_deg"] for r in ok]))
        out["per_instance"] = {
            name: dict(views=len(sel), err_mm_median=float(np.median([r["err_mm"] for r in sel])),
                       swapped=int(sum(r["swapped"] for r in sel)))
            for name in tests if (sel := [r for r in ok if r["instance"] == name])}
    out["failed"] = [r for r in rows if "failed" in r]
    log.info("%s %s keypoints in cell scenes: %s", model.category, model.variant,
             {k: v for k, v in out.items() if k not in ("per_instance", "failed", "per_keypoint")})
    return out


def run_stage(cfg: EvalKpamConfig) -> None:
    from yodo.baselines.kpam.detect import load_model

    model = load_model(cfg.checkpoint)
    metrics = keypoint_metrics(model, cfg.assets_dir, cfg.views, cfg.seed)
    metrics["checkpoint"] = str(cfg.checkpoint)
    atomic_write_json(cfg.out, metrics)
    print({k: v for k, v in metrics.items() if k not in ("per_instance", "failed", "per_keypoint")})
