"""The keypoint baselines' own accuracy where their methods meet them: held-out test instances in
fresh cell scenes, at the static camera's view (``yodo eval-kpam``, rule ``eval_kpam``).

Each view is a task env's reset (the robot at home, receptacle and object placed as the trials
place them; the same scenes as NUNOCS's ``cell_start``, ``yodo.sim.cell_start.cell_scenes``), segmented by the policy's own first look
(``yodo.policy.observe.segment_start``), then the detector: kPAM's net (``yodo eval-kpam``)
or DON's descriptor matches of each task's demo keypoints (``yodo eval-don``, rule ``eval_don``;
``match_err_*`` the same figures under DON's names, ``per_task`` each task's keypoints). Against the keypoints of the true pose
(``yodo.baselines.keypoints.ordered``; ground truth, for scoring only), ``metrics.json`` has:
- ``keypoint_err_mm_median`` / ``_p90`` over every keypoint of every view, and per keypoint;
  ``within_5mm`` the fraction within 5 mm; ``keypoint_err_px_median`` in the image;
- ``pair_axis_err_deg_median``: the axis through the two keypoints against the true axis;
- ``axis_err_deg_median`` (kPAM 2.0): its predicted orientations against the true axis;
- ``swapped_fraction``: views of instances with an up whose two keypoints came out swapped;
- ``n_test_views``, ``failures`` (no object segmented), ``detect_ms_median``, ``per_instance``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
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


def keypoint_rows(detector, assets_root: str | Path, views: int, seed: int = 0) -> tuple[list[str], list[dict]]:
    """(test instances, one row per cell scene): a detector's keypoints (``.detect(frame, mask)``,
    ``.category``: kPAM's net or DON's matches) against the true pose's."""
    from yodo.baselines.keypoints import flip_symmetric, ordered
    from yodo.perception.cloud import project
    from yodo.perception.robot_mask import RobotMasker
    from yodo.policy.observe import segment_start
    from yodo.sim.cell_start import cell_scenes

    tests, scenes = cell_scenes(assets_root, detector.category, views, seed)
    masker = RobotMasker(None)
    rows = []
    for env, name in scenes:
        try:
            frame, seg = segment_start(env.observe(), env.background_depth(), masker)
            t0 = time.perf_counter()
            det = detector.detect(frame, seg.mask)
            ms = (time.perf_counter() - t0) * 1e3
        except YodoError as e:
            rows.append(dict(instance=name, failed=str(e)))
            continue
        inst = env.episode.instance
        true_pts, true_axes = ordered(inst, env.object_pose)
        err = np.linalg.norm(det.points_world - true_pts, axis=1) * 1e3
        T = np.asarray(frame.world_T_camera, np.float64)
        true_uv = project((true_pts - T[:3, 3]) @ T[:3, :3], frame.intrinsics)
        pair = det.points_world[1] - det.points_world[0]
        row = dict(instance=name, err_mm=err.tolist(), ms=ms,
                   err_px=np.linalg.norm(det.uv - true_uv, axis=1).tolist(),
                   pair_axis_err_deg=_angle_deg(pair, true_axes[0]),
                   swapped=bool(not flip_symmetric(inst) and pair @ true_axes[0] < 0),
                   up=not flip_symmetric(inst))
        if det.axes_world is not None:
            row["axis_err_deg"] = float(np.mean([_angle_deg(a, b) for a, b in zip(det.axes_world, true_axes)]))
        rows.append(row)
    return tests, rows


def summarize(rows: list[dict], tests: list[str], keypoints) -> dict:
    ok = [r for r in rows if "failed" not in r]
    out = dict(keypoints=list(keypoints), n_test_views=len(ok), failures=len(rows) - len(ok))
    if ok:
        errs = np.array([r["err_mm"] for r in ok])
        out.update(keypoint_err_mm_median=float(np.median(errs)),
                   keypoint_err_mm_p90=float(np.percentile(errs, 90)),
                   keypoint_err_px_median=float(np.median([r["err_px"] for r in ok])),
                   within_5mm=float(np.mean(errs < 5.0)),
                   per_keypoint={n: dict(err_mm_median=float(np.median(errs[:, i])),
                                         err_mm_p90=float(np.percentile(errs[:, i], 90)))
                                 for i, n in enumerate(keypoints)},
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
    return out


def _brief(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in ("per_instance", "failed", "per_keypoint", "per_task")}


def keypoint_metrics(model, assets_root: str | Path, views: int, seed: int = 0) -> dict:
    tests, rows = keypoint_rows(model, assets_root, views, seed)
    out = dict(category=model.category, variant=model.variant, **summarize(rows, tests, model.keypoints))
    log.info("%s %s keypoints in cell scenes: %s", model.category, model.variant, _brief(out))
    return out


def run_stage(cfg: EvalKpamConfig) -> None:
    from yodo.baselines.kpam.detect import load_model

    model = load_model(cfg.checkpoint)
    metrics = keypoint_metrics(model, cfg.assets_dir, cfg.views, cfg.seed)
    metrics["checkpoint"] = str(cfg.checkpoint)
    atomic_write_json(cfg.out, metrics)
    print(_brief(metrics))


@dataclass
class EvalDonConfig:
    checkpoint: str = MISSING  # model.pt of rule train_don
    # keypoints.json of rule don_keypoints, one per task of the category: each task's keypoints
    # as given on its demo object, matched in the same cell scenes
    references: list[str] = field(default_factory=list)
    assets_dir: str = "results/assets"
    views: int = 63
    seed: int = 0
    out: str = MISSING  # metrics.json


def validate_don(cfg: EvalDonConfig) -> None:
    require(cfg.views >= 1, "views", f"must be >= 1, got {cfg.views}")
    require(len(cfg.references) >= 1, "references", "needs at least one keypoints.json (rule don_keypoints)")


def run_don_stage(cfg: EvalDonConfig) -> None:
    """DON's correspondence accuracy: each task's demo keypoints found by their nearest
    descriptors in the test scenes, pooled over the tasks (``match_err_*``), and per task."""
    from yodo.baselines.don.match import DonKeypoints, load_model, load_reference

    model = load_model(cfg.checkpoint)
    rows, per_task, tests = [], {}, []
    for path in cfg.references:
        ref = load_reference(path, category=model.category, descriptor_dim=model.cfg.descriptor_dim)
        tests, task_rows = keypoint_rows(DonKeypoints(model, ref), cfg.assets_dir, cfg.views, cfg.seed)
        per_task[ref.task] = _brief(summarize(task_rows, tests, ref.names))
        rows += task_rows
    pooled = summarize(rows, tests, ref.names)
    metrics = dict(category=model.category, variant="don", **pooled, per_task=per_task,
                   checkpoint=str(cfg.checkpoint), references=list(cfg.references))
    for k in ("median", "p90"):
        if f"keypoint_err_mm_{k}" in pooled:
            metrics[f"match_err_mm_{k}"] = pooled[f"keypoint_err_mm_{k}"]
    if "keypoint_err_px_median" in pooled:
        metrics["match_err_px_median"] = pooled["keypoint_err_px_median"]
    atomic_write_json(cfg.out, metrics)
    print(_brief(metrics))
