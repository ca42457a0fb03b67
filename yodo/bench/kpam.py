"""`yodo bench kpam`: the kPAM keypoint nets where their policies meet them, and the goal solver.

For each category with a trained net (``results/baselines/<variant>/<category>/model.pt``):
its keypoint accuracy and detection time on ``views`` fresh cell scenes of the test instances
(``yodo.sim.cell_keypoints``, the policy's own segmentation), and the goal optimiser's solve
time on the task's true keypoints. Figures per net: ``keypoint_err_mm_median`` / ``_p90``,
``pair_axis_err_deg_median``, ``axis_err_deg_median`` (kPAM 2.0), ``swapped_fraction``,
``detect_ms_median``; per task ``goal_ms_median`` / ``_max`` and ``goal_feasible``.

Args: variants=kpam,kpam2 (a comma list), views=N (default 14), seed=N,
baselines=results/baselines, assets=results/assets.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from yodo.bench.options import parse

DEFAULTS = dict(variants="kpam,kpam2", views=14, seed=0, baselines="results/baselines",
                assets="results/assets")
TASKS = {"battery": ("battery_standing", "battery_assembly"), "gear": ("gear_insertion",)}


def _goal_times(task: str, assets: str, scenes: int, seed: int) -> dict:
    """The goal solver on the true keypoints of seeded cell scenes and the true receptacle pose."""
    from yodo.baselines.keypoints import names, ordered
    from yodo.baselines.kpam.goal import load_task_spec, solve_goal
    from yodo.sim.oracle_stage import make_env

    env = make_env(task, assets_dir=assets)
    spec = load_task_spec(task, names(env.category))
    tests = sorted(e["name"] for e in env._manifest["instances"] if e["split"] == "test")
    ms, ok = [], 0
    try:
        for k in range(scenes):
            env.reset(seed=seed + k, options=dict(instance=tests[k % len(tests)]))
            inst, rec = env.episode.instance, env.episode.receptacle
            pts, axes = ordered(inst, env.object_pose)
            t0 = time.perf_counter()
            res = solve_goal(spec, pts, axes, variant="kpam2", world_T_receptacle=env.receptacle_pose,
                             receptacle_kind=rec["kind"], receptacle_params=rec["params"],
                             object_radius_m=inst["extents_m"][0] / 2)
            ms.append((time.perf_counter() - t0) * 1e3)
            ok += bool(res.feasible)
    finally:
        env.close()
    return dict(goal_ms_median=round(float(np.median(ms)), 2), goal_ms_max=round(float(np.max(ms)), 2),
                goal_feasible=f"{ok}/{scenes}")


def run(args: list[str]) -> dict:
    from yodo.sim.cell_keypoints import keypoint_metrics
    from yodo.baselines.kpam.detect import load_model

    opts, _ = parse(args, DEFAULTS, minimum=dict(views=1))
    out = {}
    for variant in [v for v in opts["variants"].split(",") if v]:
        for category in ("gear", "battery"):
            path = Path(opts["baselines"]) / variant / category / "model.pt"
            if not path.is_file():
                out[f"{variant}_{category}"] = f"no model at {path} (rule train_kpam)"
                continue
            m = keypoint_metrics(load_model(path), opts["assets"], opts["views"], opts["seed"])
            out[f"{variant}_{category}"] = {k: (round(v, 3) if isinstance(v, float) else v)
                                            for k, v in m.items()
                                            if k not in ("per_instance", "failed", "keypoints")}
    for category, tasks in TASKS.items():
        for task in tasks:
            out[task] = _goal_times(task, opts["assets"], opts["views"], opts["seed"])
    return out
