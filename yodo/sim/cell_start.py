"""NUNOCS where the method meets it: the start of a cell episode, seen through the method's own
first look (`yodo.policy.observe`: background, table plane, robot mask, DBSCAN, then NUNOCS).

``yodo eval-nunocs cell_start_views=N`` adds the figures to ``metrics.json`` as ``cell_start``:
N seeded cell scenes (the task env's reset: the robot at home, the receptacle and the object
placed as the trials place them) of the test instances in turn. Against ground truth, of the
category frame (the NUNOCS box centred on the object):
- ``rot_err_deg_median``: the angle between the z axes (unsigned for a flip-symmetric gear);
- ``trans_err_mm_median`` in 3D, ``lateral_err_mm_median`` / ``_p90`` in the table plane;
- ``flip_fraction``: views turned over end for end, of instances with an up.
A scene where no object is found counts as a failure (``failures``) and in no median.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from yodo.errors import YodoError

log = logging.getLogger("yodo.nunocs.eval")
SCENES = {"gear": ("gear_insertion", {"clearance_mm": 0.5}), "battery": ("battery_standing", {})}


def true_box(env) -> np.ndarray:
    """world_T_box of the object's category frame now (its box centre, its axes): ground truth."""
    box = np.eye(4)
    box[:3, 3] = np.mean(env.episode.instance["bounds_m"], axis=0)
    return env.object_pose @ box


def box_errors(env, world_T_box: np.ndarray, truth: np.ndarray | None = None) -> dict:
    """An estimate of the category frame against the truth (``true_box`` now, or as given): the
    angle between the z axes
    (unsigned for a flip-symmetric instance), the 3D and table-plane offsets of the centre, and
    whether it is turned over end for end (instances with an up only)."""
    from yodo.perception.cloud import z_axis_angle_deg

    truth = true_box(env) if truth is None else truth
    flip = bool(env.episode.instance.get("symmetry", {}).get("flip", False))
    c = float(np.clip(world_T_box[:3, 2] @ truth[:3, 2], -1.0, 1.0))
    d = (world_T_box[:3, 3] - truth[:3, 3]) * 1e3
    return dict(flip_symmetric=flip,
                rot_err_deg=z_axis_angle_deg(world_T_box[:3, :3], truth[:3, :3], flip),
                trans_err_mm=float(np.linalg.norm(d)), lateral_err_mm=float(np.linalg.norm(d[:2])),
                turned_over=not flip and c < 0)


def cell_scenes(assets_root: str | Path, category: str, views: int, seed: int = 0):
    """(the test instances, a generator of (env, instance) after each of ``views`` seeded resets
    of the category's task env, the test instances in turn); the env closes when it ends."""
    from yodo.sim.oracle_stage import make_env

    task, options = SCENES[category]
    env = make_env(task, assets_dir=str(assets_root))
    tests = sorted(e["name"] for e in env._manifest["instances"] if e["split"] == "test")

    def scenes():
        try:
            for k in range(views):
                name = tests[k % len(tests)]
                env.reset(seed=int(np.random.SeedSequence([seed, k]).generate_state(1)[0] % 2**31),
                          options=dict(instance=name, **options))
                yield env, name
        finally:
            env.close()

    return tests, scenes()


def cell_start_metrics(assets_root: str | Path, category: str, model, views: int,
                       seed: int = 0) -> dict:
    from yodo.perception.robot_mask import RobotMasker
    from yodo.policy.observe import estimate_start

    tests, scenes = cell_scenes(assets_root, category, views, seed)
    masker = RobotMasker(None)
    rows = []
    for env, name in scenes:
        try:
            est = estimate_start(env.observe(), env.background_depth(), model, masker)
        except YodoError as e:
            rows.append(dict(instance=name, failed=str(e)))
            continue
        rows.append(dict(instance=name, **box_errors(env, est.world_T_box), points=est.segment.size))
    ok = [r for r in rows if "failed" not in r]
    col = lambda key: np.array([r[key] for r in ok], float)  # noqa: E731
    out = dict(views=len(rows), failures=len(rows) - len(ok))
    if ok:
        out.update(rot_err_deg_median=float(np.median(col("rot_err_deg"))),
                   trans_err_mm_median=float(np.median(col("trans_err_mm"))),
                   lateral_err_mm_median=float(np.median(col("lateral_err_mm"))),
                   lateral_err_mm_p90=float(np.percentile(col("lateral_err_mm"), 90)),
                   flip_fraction=float(np.mean([r["turned_over"] for r in ok])))
        out["per_instance"] = {
            name: dict(views=len(sel), rot_err_deg_median=float(np.median([r["rot_err_deg"] for r in sel])),
                       trans_err_mm_median=float(np.median([r["trans_err_mm"] for r in sel])),
                       turned_over=int(sum(r["turned_over"] for r in sel)))
            for name in tests if (sel := [r for r in ok if r["instance"] == name])}
    out["failed"] = [r for r in rows if "failed" in r]
    log.info("%s cell starts: %s", category, {k: v for k, v in out.items()
                                               if k not in ("per_instance", "failed")})
    return out


def run_eval_stage(cfg) -> None:
    """``yodo eval-nunocs``: the held-out views (yodo.nunocs.evaluate) and the cell starts."""
    from yodo.nunocs.evaluate import evaluate

    extra = None
    if cfg.cell_start_views:
        root = Path(cfg.assets_dir).parent  # the task envs take the folder of all categories
        extra = lambda model: cell_start_metrics(root, cfg.category.name, model,  # noqa: E731
                                                 cfg.cell_start_views)
    evaluate(cfg, cell_start=extra)
