"""The ``eval-nunocs`` stage: 9D pose accuracy on held-out test instances in fresh scenes.

The scenes are datagen shards of the *test* split (rule ``datagen_eval``), made with their own
seed; no test instance is ever in the training shards. Metrics:
- rotation error, symmetry-aware: the category is symmetric about its z axis, so the error is
  the angle between the predicted and true z axes; for an instance that is also symmetric under a
  flip (``symmetry.flip`` in the assets manifest: a gear without a hub) the axes are unsigned, as
  up and down cannot be told apart;
- translation error of the NUNOCS box centre;
- per-axis scale error, |predicted extent - true extent| / true extent, per axis;
- NOCS-style accuracy: the fraction of views within 5 deg and 5 mm, and within 10 deg and 10 mm.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import YodoError, require
from yodo.io import atomic_write_json, read_json
from yodo.perception.cloud import z_axis_angle_deg

log = logging.getLogger("yodo.nunocs.eval")


@dataclass
class EvalNunocsConfig:
    category: CategoryConfig = field(default_factory=CategoryConfig)
    checkpoint: str = MISSING  # model.pt of rule train_nunocs
    data_dir: str = MISSING  # test-split datagen shards of rule datagen_eval
    assets_dir: str = MISSING  # the assets manifest: which test instances are flip-symmetric
    out: str = MISSING  # metrics.json
    max_views: int = 0  # 0: all views in data_dir
    # Seeded cell scenes of the test instances, seen through the method's own first look
    # (metrics.json's cell_start, yodo.sim.cell_start); 0: none.
    cell_start_views: int = 0


def validate(cfg: EvalNunocsConfig) -> None:
    from yodo.assets.categories import get

    get(cfg.category.name)
    require(cfg.max_views >= 0, "max_views", f"must be >= 0, got {cfg.max_views}")
    require(cfg.cell_start_views >= 0, "cell_start_views", f"must be >= 0, got {cfg.cell_start_views}")


def metrics(rot_deg, trans_mm, scale_pct) -> dict:
    rot_deg, trans_mm, scale_pct = map(np.asarray, (rot_deg, trans_mm, scale_pct))
    return {
        "rot_err_deg_median": float(np.median(rot_deg)),
        "rot_err_deg_mean": float(np.mean(rot_deg)),
        "trans_err_mm_median": float(np.median(trans_mm)),
        "trans_err_mm_mean": float(np.mean(trans_mm)),
        "scale_err_pct_median": float(np.median(scale_pct)),
        "scale_err_pct_median_per_axis": [float(x) for x in np.median(scale_pct, axis=0)],
        "acc_5deg_5mm": float(np.mean((rot_deg < 5) & (trans_mm < 5))),
        "acc_10deg_10mm": float(np.mean((rot_deg < 10) & (trans_mm < 10))),
        # Diagnostics: how many views have the axis upside down where that is an error (the
        # instance is not flip-symmetric), and the error if the axis's sign were ignored for all.
        "flip_fraction": float(np.mean(rot_deg > 90)),
        "rot_err_deg_median_unsigned_axis": float(np.median(np.minimum(rot_deg, 180.0 - rot_deg))),
    }


def evaluate(cfg: EvalNunocsConfig, cell_start=None) -> dict:
    """The metrics, written to cfg.out; cell_start(model) -> dict adds metrics.json's
    cell_start before anything is written."""
    from yodo.assets.symmetry import load_flips
    from yodo.nunocs.dataset import NunocsDataset
    from yodo.nunocs.infer import load_model, predict

    Path(cfg.out).unlink(missing_ok=True)
    model = load_model(cfg.checkpoint)
    data_manifest = read_json(Path(cfg.data_dir) / "manifest.json", produced_by="datagen_eval")
    if data_manifest.get("split") != "test":
        raise YodoError(f"{cfg.data_dir} holds '{data_manifest.get('split')}' scenes; evaluation needs "
                        "held-out test instances (datagen split=test)")
    ds = NunocsDataset(cfg.data_dir)
    n = len(ds) if cfg.max_views == 0 else min(cfg.max_views, len(ds))
    batch = ds.get(np.arange(n))
    names = data_manifest["instances"]
    flips = load_flips(cfg.assets_dir, names)
    inst = np.asarray(batch["instance"][:n])
    rot, trans, scale, ms, failures = [], [], [], [], 0
    for i in range(n):
        t0 = time.perf_counter()
        try:
            pose = predict(model, batch["points"][i])
        except YodoError:
            failures += 1  # counted as a failure, with worst-case errors
            rot.append(180.0)
            trans.append(1e3)
            scale.append([100.0] * 3)
            continue
        ms.append((time.perf_counter() - t0) * 1e3)
        T = batch["camera_T_nunocs"][i].astype(np.float64)
        ext = batch["extents"][i].astype(np.float64)
        rot.append(z_axis_angle_deg(pose.R, T[:3, :3], bool(flips[inst[i]])))
        trans.append(float(np.linalg.norm(pose.t - T[:3, 3]) * 1e3))
        # x and y are interchangeable under the symmetry about z: compare sorted radial extents.
        pred = np.r_[np.sort(pose.extents[:2]), pose.extents[2]]
        true = np.r_[np.sort(ext[:2]), ext[2]]
        scale.append(list(np.abs(pred - true) / true * 100.0))
    out = metrics(rot, trans, scale)
    # Per test instance: where the errors come from.
    out["per_instance"] = {
        names[k]: {key: metrics(np.asarray(rot)[inst == k], np.asarray(trans)[inst == k],
                                np.asarray(scale)[inst == k])[key]
                   for key in ("rot_err_deg_median", "trans_err_mm_median", "scale_err_pct_median", "flip_fraction")}
        | {"views": int((inst == k).sum()), "flip_symmetric": bool(flips[k])}
        for k in range(len(names)) if (inst == k).any()}
    out.update({
        "category": cfg.category.name,
        "n_test_views": int(n),
        "fit_failures": int(failures),
        "test_instances": names,
        "flip_symmetric_instances": [name for name, f in zip(names, flips) if f],
        "infer_ms_median": float(np.median(ms)) if ms else None,
        "checkpoint": str(cfg.checkpoint),
        "data_dir": str(cfg.data_dir),
    })
    if cell_start is not None:
        out["cell_start"] = cell_start(model)
    atomic_write_json(cfg.out, out)
    log.info("%s: rot %.2f deg, trans %.2f mm, scale %.2f %% (medians), acc 5deg/5mm %.2f over %d views",
             cfg.category.name, out["rot_err_deg_median"], out["trans_err_mm_median"],
             out["scale_err_pct_median"], out["acc_5deg_5mm"], n)
    return out
