"""`yodo bench receptacle`: receptacle pose from one depth image of the real cell scene.

Each scene is a seeded reset of a task env (the robot at home, the object on the table, the
receptacle at a random place and yaw in its region): shafts (gear insertion), platforms (battery
standing) and trays (battery assembly), over the test instances in turn. The estimator
(`yodo.perception.receptacle_pose`) gets the camera frame, the receptacle's CAD model and kind,
and the centre of the receptacle region of the cell layout as its only prior; it is scored
against the simulator's pose modulo the receptacle's symmetry (a tray's half turn included).
Figures: ``trans_err_mm_mean`` / ``_max``, ``rot_err_deg_mean`` / ``_max``, ``failures`` (an
estimator error counts as one), ``ms_median`` per estimate, and one row per scene.

Args: scenes=N per task (default 5), seed=N.
"""

from __future__ import annotations

import time

import numpy as np

from yodo.bench.options import parse

DEFAULTS = dict(scenes=5, seed=0, assets="results/assets")
TASKS = ("gear_insertion", "battery_standing", "battery_assembly")


def run(args: list[str]) -> dict:
    import trimesh

    from yodo.errors import YodoError
    from yodo.perception.receptacle_pose import estimate_receptacle_pose, symmetric_errors
    from yodo.sim.oracle_stage import make_env

    opts, _ = parse(args, DEFAULTS, minimum=dict(scenes=1))
    rows, times = [], []
    for task in TASKS:
        env = make_env(task, assets_dir=opts["assets"])
        tests = [e["name"] for e in env._manifest["instances"] if e["split"] == "test"]
        (x0, x1), (y0, y1) = env.task.receptacle_region_m
        region_centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        for k in range(opts["scenes"]):
            env.reset(seed=opts["seed"] + k, options={"instance": tests[k % len(tests)]})
            rec = env.episode.receptacle
            mesh = trimesh.load(env._root / rec["mesh"], force="mesh")
            frame = env.observe().frame
            row = {"task": task, "instance": env.episode.instance["name"], "receptacle": rec["name"],
                   "kind": rec["kind"]}
            t0 = time.perf_counter()
            try:
                est = estimate_receptacle_pose(frame, mesh, rec["kind"], near_world=region_centre)
            except YodoError as e:
                rows.append(row | {"failed": str(e)})
                continue
            times.append((time.perf_counter() - t0) * 1e3)
            te, re = symmetric_errors(est.world_T_receptacle, env.receptacle_pose, rec["kind"])
            rows.append(row | {"trans_err_mm": round(te, 3), "rot_err_deg": round(re, 3),
                               "fitness": round(float(est.fitness), 3)})
        env.close()
    ok = [r for r in rows if "failed" not in r]
    te = np.array([r["trans_err_mm"] for r in ok]) if ok else np.array([np.nan])
    re = np.array([r["rot_err_deg"] for r in ok]) if ok else np.array([np.nan])
    return {"scenes": len(rows), "failures": len(rows) - len(ok),
            "trans_err_mm_mean": round(float(te.mean()), 3), "trans_err_mm_max": round(float(te.max()), 3),
            "rot_err_deg_mean": round(float(re.mean()), 3), "rot_err_deg_max": round(float(re.max()), 3),
            "ms_median": round(float(np.median(times)), 1) if times else None, "per_scene": rows}
