"""`yodo bench tracker suite=cell`: the tracker on whole oracle episodes recorded in the cell.

The data are what the tracker's consumer (CatBC, the demo parse) feeds it: the cell camera at
its 10 Hz through the privileged oracle's episodes (`yodo.sim.recording`): the object at rest
while the arm approaches, the grasp and lift, the transport, and the last inch from the keypose
through contact, release and retreat. Episodes: every TEST instance of each task, in the open
and the wall layout (gears cycle through their shafts' clearances), interleaved across tasks so
that any first N cover all three.

The tracker runs as a policy runs it (`yodo.perception.cell_tracking.CellTracker`): started
from frame 0's true mask and pose (NUNOCS's in the method) and the object's box, then given only
each frame's Observation and whether the fingers hold the object (commanded shut and stopped
apart: the policy's own command and the measured opening). Scoring, as the synthetic suite
(`yodo.bench.tracker.pose_errors`): translation of the object-frame origin, which lies on the
symmetry axis, and rotation modulo the turn about it, per phase. An episode is lost if any frame
reports lost. Only the tracker's steps are timed, each worker pinned to its own core.

Args (key=value): episodes=N (default 50, all: 14 gear, 18 standing, 18 assembly), seed=S,
assets=DIR (gear/ and battery/ builds; by default built into a temporary folder), cache=DIR
(keep recordings there and replay them on the next run; about 80 MB an episode), workers=W,
robot_filter=, hand_prior= (ablations), and any TrackerConfig field.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from yodo.bench.options import bench_assets, parse
from yodo.errors import ConfigError

TASKS = ("gear_insertion", "battery_standing", "battery_assembly")
PHASES = ("approach", "grasp", "transport", "last_inch")
ORACLE_ATTEMPTS = 3


@dataclass
class CellBenchOptions:
    suite: str = "cell"
    episodes: int = 50
    seed: int = 0
    assets: str = ""
    cache: str = ""
    workers: int = 2
    robot_filter: bool = True
    hand_prior: bool = True


def parse_options(args: list[str]):
    """(CellBenchOptions, TrackerConfig), validated."""
    from yodo.perception.tracker import TrackerConfig, validate

    bench = asdict(CellBenchOptions())
    tunable = {k: v for k, v in asdict(TrackerConfig()).items() if k not in bench}
    opts, tracker = parse(args, bench, {"episodes": 1, "workers": 1}, tunable)
    cfg = TrackerConfig(**tracker)
    validate(cfg, prefix="")
    return CellBenchOptions(**opts), cfg


def episode_plan(assets: Path, n: int, seed: int) -> list[dict]:
    """The first n episodes: per task, each test instance in the open and the wall layout,
    round-robin across the tasks."""
    import json

    per_task = []
    for t, task in enumerate(TASKS):
        category = "gear" if task == "gear_insertion" else "battery"
        manifest = json.loads((assets / category / "manifest.json").read_text())
        tests = [e["name"] for e in manifest["instances"] if e["split"] == "test"]
        if not tests:
            raise ConfigError("assets", f"no {category} test instances under {assets}")
        rows = []
        for k, (inst, wall) in enumerate((i, w) for i in tests for w in (False, True)):
            opts = dict(instance=inst)
            if task == "gear_insertion":
                shafts = sorted(r["params"]["nominal_clearance_mm"] for r in manifest["receptacles"]
                                if r.get("for_instance") == inst and r["kind"] == "shaft")
                opts["clearance_mm"] = shafts[k % len(shafts)]
            s = int(np.random.SeedSequence([seed, t, k]).generate_state(1)[0] % 2**31)
            rows.append(dict(task=task, obstacle=wall, seed=s, options=opts))
        per_task.append(rows)
    order = [r for k in range(max(map(len, per_task))) for rows in per_task if k < len(rows)
             for r in [rows[k]]]
    if n > len(order):
        raise ConfigError("episodes", f"at most {len(order)} episodes (every test instance of "
                                      f"every task, open and wall), got {n}")
    return order[:n]


def episode_name(ep: dict) -> str:
    tol = ep["options"].get("clearance_mm")
    tol = "" if tol is None else f"_{tol:g}mm"
    layout = "wall" if ep["obstacle"] else "open"
    return f"{ep['task']}_{ep['options']['instance']}{tol}_{layout}_{ep['seed']}"


def recording_for(ep: dict, assets: Path, cache: str):
    """The episode's recording: replayed from the cache, else recorded (and cached)."""
    from yodo.errors import ArtifactError
    from yodo.sim.oracle_stage import make_env
    from yodo.sim.recording import CellRecording, record_oracle_episode

    path = Path(cache) / f"{episode_name(ep)}.npz" if cache else None
    if path is not None and path.is_file():
        try:
            return CellRecording.load(path)
        except ArtifactError:
            path.unlink()  # a damaged cache entry is recorded again
    env = make_env(ep["task"], assets_dir=str(assets), obstacle=ep["obstacle"])
    try:
        # The suite measures tracking through a whole manipulation: an episode whose oracle
        # failed (a cell that rolled off) is recorded again at the next seed, as a failed demo is.
        for attempt in range(ORACLE_ATTEMPTS):
            seed = ep["seed"] if attempt == 0 else int(
                np.random.SeedSequence([ep["seed"], attempt]).generate_state(1)[0] % 2**31)
            rec = record_oracle_episode(env, seed=seed, options=dict(ep["options"]))
            rec.meta["attempts"] = attempt + 1
            if rec.meta["oracle_success"]:
                break
    finally:
        env.close()
    if path is not None:
        rec.save(path)
    return rec


def track_recording(rec, cfg=None, *, robot_filter=True, hand_prior=True, frames=None):
    """Run the tracker over a recording as a policy would, from frame 0 (its mask and pose)
    over frames (indices, increasing; by default all the others): per-frame errors (n, 3), step
    seconds (n, 2: wall, CPU), lost flags and results."""
    from yodo.bench.tracker import pose_errors
    from yodo.perception.cell_tracking import CellTracker, CellTrackingConfig, holds_object
    from yodo.perception.tracker import TrackerConfig

    tracking = CellTrackingConfig(tracker=cfg or TrackerConfig(), robot_filter=robot_filter,
                                  hand_prior=hand_prior)
    tracker = CellTracker(tracking, background_depth=rec.background)
    tracker.start(rec.observation(0), rec.mask0, rec.object_pose[0], bounds=rec.bounds)
    errs, times, lost, results = [], [], [], []
    for i in range(1, len(rec)) if frames is None else frames:
        held = holds_object(rec.opening_cmd_m[i], rec.opening_m[i],
                            min_gap_m=tracking.hold_min_gap_m)
        obs = rec.observation(i)
        t0, c0 = time.perf_counter(), time.process_time()
        res = tracker.step(obs, holding=held)
        times.append((time.perf_counter() - t0, time.process_time() - c0))
        errs.append(pose_errors(res.pose, rec.object_pose[i]))
        lost.append(res.lost)
        results.append(res)
    return np.asarray(errs), np.asarray(times), np.asarray(lost), results


def _stats(err: np.ndarray, prefix: str) -> dict:
    if len(err) == 0:
        return {}
    r = lambda x: round(float(x), 3)  # noqa: E731
    return {f"{prefix}_trans_err_mm_mean": r(err[:, 0].mean()),
            f"{prefix}_trans_err_mm_p95": r(np.percentile(err[:, 0], 95)),
            f"{prefix}_trans_err_mm_max": r(err[:, 0].max()),
            f"{prefix}_rot_err_deg_mean": r(err[:, 1].mean()),
            f"{prefix}_rot_err_deg_p95": r(np.percentile(err[:, 1], 95)),
            f"{prefix}_rot_err_deg_max": r(err[:, 1].max()),
            f"{prefix}_frames": int(len(err))}


def _one_episode(job):
    """Worker: record or replay one episode and track it (module level, for the pool)."""
    import cv2

    ep, assets, opts, cfg = job
    cv2.setNumThreads(1)
    rec = recording_for(ep, Path(assets), opts.cache)
    err, dt, lost, results = track_recording(rec, cfg, robot_filter=opts.robot_filter,
                                             hand_prior=opts.hand_prior)
    phase = rec.phase[1:]
    first_lost = int(np.argmax(lost)) if lost.any() else None
    row = dict(episode=episode_name(ep), frames=len(rec), oracle_success=rec.meta["oracle_success"],
               oracle_attempts=rec.meta.get("attempts", 1), recorded_seed=rec.meta["seed"],
               hidden_frames=int((rec.visible_px[1:] == 0).sum()),
               poor_frames=int(sum(bool(r.reason) for r in results)),
               lost=bool(lost.any()), lost_at=None if first_lost is None else first_lost + 1,
               lost_reason="" if first_lost is None else results[first_lost].reason)
    for p in PHASES:
        s = _stats(err[phase == p], p)
        row.update({k: v for k, v in s.items() if "mean" in k or "max" in k})
    worst = int(np.argmax(err[:, 0]))
    row.update(trans_err_mm_max_at=worst + 1, trans_err_mm_max_phase=str(phase[worst]))
    return row, err, phase, dt


def _progress(results, total: int) -> list:
    """The episodes' results in order, a line on stderr as each arrives (a run is minutes)."""
    import sys

    out, t0 = [], time.perf_counter()
    for k, res in enumerate(results, start=1):
        row = res[0]
        print(f"yodo bench tracker suite=cell: {k}/{total} {row['episode']}: "
              f"{'LOST at ' + str(row['lost_at']) if row['lost'] else 'kept'}, last inch "
              f"{row.get('last_inch_trans_err_mm_mean', float('nan')):.2f} mm mean "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        out.append(res)
    return out


def _pinned(counter) -> None:
    """Pool initializer: each worker on a core of its own (`yodo.cores`: that is also what
    makes a track the same on every run)."""
    from yodo.cores import pin_one_core

    with counter.get_lock():
        k = counter.value
        counter.value += 1
    pin_one_core(k)


def run(args: list[str]) -> dict:
    import multiprocessing as mp

    opts, cfg = parse_options(list(args))
    if opts.suite != "cell":
        raise ConfigError("suite", f"this is the cell suite; got {opts.suite!r}")
    with tempfile.TemporaryDirectory() as tmp:
        assets = bench_assets(opts.assets, tmp)
        plan = episode_plan(assets, opts.episodes, opts.seed)
        jobs = [(ep, str(assets), opts, cfg) for ep in plan]
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
        workers = min(opts.workers, len(jobs), len(cores))
        if workers == 1:
            from yodo.bench.camera import _one_core

            with _one_core():
                out = _progress(map(_one_episode, jobs), len(jobs))
        else:
            ctx = mp.get_context("spawn")  # SAPIEN and torch do not survive a fork
            with ctx.Pool(workers, initializer=_pinned,
                          initargs=(ctx.Value("i", 0),)) as pool:
                out = _progress(pool.imap(_one_episode, jobs, chunksize=1), len(jobs))
    rows = [o[0] for o in out]
    err = np.concatenate([o[1] for o in out])
    phase = np.concatenate([o[2] for o in out])
    task = np.concatenate([[ep["task"]] * len(o[1]) for ep, o in zip(plan, out)])
    dt = np.concatenate([o[3] for o in out])
    result = dict(suite="cell", episodes=len(rows),
                  lost_episodes=int(sum(r["lost"] for r in rows)),
                  oracle_failures=int(sum(not r["oracle_success"] for r in rows)),
                  oracle_retries=int(sum(r["oracle_attempts"] - 1 for r in rows)),
                  frames=int(len(err)), rate_hz=10.0,
                  hidden_frames=int(sum(r["hidden_frames"] for r in rows)),
                  poor_frames=int(sum(r["poor_frames"] for r in rows)),
                  robot_filter=opts.robot_filter, hand_prior=opts.hand_prior)
    for p in PHASES:
        result.update(_stats(err[phase == p], p))
    result.update(_stats(err, "all"))
    result["per_task"] = {
        t: {k: v for p in ("transport", "last_inch")
            for k, v in _stats(err[(task == t) & (phase == p)], p).items()
            if k.endswith(("_mean", "_max"))}
        for t in TASKS if (task == t).any()}
    result.update(
        hz=round(float(1.0 / dt[:, 0].mean()), 1),
        ms_per_frame=round(1e3 * float(dt[:, 0].mean()), 3),
        ms_per_frame_p95=round(1e3 * float(np.percentile(dt[:, 0], 95)), 3),
        cpu_hz=round(float(1.0 / dt[:, 1].mean()), 1),
        cores_per_worker=1, workers=workers, per_episode=rows)
    return result
