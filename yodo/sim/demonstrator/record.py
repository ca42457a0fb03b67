"""`yodo record-demo task=<t> strategy=<s> [instance=...] seed=`: one demonstration video.

One TRAINING object (a seeded pick from the train split, or ``instance=``) is demonstrated in
the open cell, recorded by the cell camera at its rate from the first frame (the object alone on
the table, the hand out of contact) to the end of settling after the hand lets go. A human
demonstrator is a hand of its own (``hand.py``) moving as a person does (``motion.py``) along
the task's strategy (``strategies.py``); a teleoperated one is the robot, driven by the oracle's
motion utilities along the same top-down strategy, its joints logged with the video.

Written under ``out_dir`` (``results/demos/<task>/<strategy>/``): ``video.npz`` (what the method
sees, ``yodo.demo.video``), ``ground_truth.npz`` (per frame the object's, receptacle's and hand's
true poses, the phase, the demo's verdict, and the hand's path at the control rate; scoring
only) and ``record.json`` (the summary). A demo that fails its task's own check is tried again
at the next seed, up to ``attempts`` times, then the stage fails: a demo is never silently kept.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from omegaconf import MISSING

from yodo.demo.video import DemoVideo
from yodo.errors import ConfigError, YodoError, require
from yodo.io import atomic_write_json, stored_depth, write_npz
from yodo.sim.demonstrator.hand import DemoHand, HandConfig, hand_mesh
from yodo.sim.demonstrator.motion import HumanMotionConfig, validate as validate_motion
from yodo.sim.demonstrator.strategies import STRATEGIES, check_strategy, human_path

log = logging.getLogger("yodo.record_demo")


@dataclass
class RecordDemoConfig:
    task: str = MISSING
    strategy: str = MISSING  # human_naive | human_pivot | teleop_naive (per task: strategies.py)
    instance: Optional[str] = None  # a TRAINING instance; None: a seeded pick of the train split
    clearance_mm: float = 0.5  # gear insertion: the demo gear's shaft
    seed: int = 0
    attempts: int = 5  # seeds tried (seed, seed + 1, ...) before a failing demo is an error
    assets_dir: str = "results/assets"
    out_dir: str = MISSING
    hand: HandConfig = field(default_factory=HandConfig)
    motion: HumanMotionConfig = field(default_factory=HumanMotionConfig)


def validate(cfg: RecordDemoConfig) -> None:
    try:
        check_strategy(cfg.task, cfg.strategy)
    except YodoError as e:
        raise ConfigError("strategy" if cfg.task in STRATEGIES else "task", str(e)) from None
    require(cfg.attempts >= 1, "attempts", f"must be >= 1, got {cfg.attempts}")
    require(cfg.clearance_mm > 0, "clearance_mm", f"must be > 0, got {cfg.clearance_mm}")
    validate_motion(cfg.motion)


def pick_instance(manifest: dict, name: str | None, seed: int, category: str) -> str:
    """The demo object: a training instance, seeded, or the one named (never a test one)."""
    train = sorted(e["name"] for e in manifest["instances"] if e["split"] == "train")
    if name is None:
        if not train:
            raise YodoError(f"the {category} manifest has no training instances")
        return train[int(np.random.default_rng([seed, 15]).integers(len(train)))]
    split = {e["name"]: e["split"] for e in manifest["instances"]}
    if name not in split:
        raise ConfigError("instance", f"{name!r} is not a {category} instance; training "
                          f"instances: {', '.join(train)}")
    if split[name] != "train":
        raise ConfigError("instance", f"{name!r} is a {split[name]} instance; the paper "
                          f"demonstrates with a training object ({', '.join(train)})")
    return name


class _Run:
    """One attempt: the scene reset, the demonstrator, the camera sampling."""

    def __init__(self, env, cfg: RecordDemoConfig, seed: int, instance: str):
        self.env, self.cfg, self.seed = env, cfg, seed
        options = dict(instance=instance)
        if env.task_name == "gear_insertion":
            options["clearance_mm"] = cfg.clearance_mm
        env.reset(seed=seed, options=options)
        self.human = cfg.strategy.startswith("human")
        self.phase = "approach"
        self.current_phase = lambda: self.phase
        self.hand_log: list[tuple[float, np.ndarray]] = []

    def hand_pose(self) -> np.ndarray:
        if self.human:
            return self.hand.pose
        return self.env.agent.link_pose("tcp")

    def run(self) -> dict:
        from yodo.sim.recording import CameraSampler

        env = self.env
        if self.human:
            rng = np.random.default_rng([self.seed, 16])
            self.path, obj_T_grip, geometry = human_path(env, self.cfg.strategy, rng,
                                                         self.cfg.motion)
            mesh = hand_mesh(*geometry, self.cfg.hand)
            self.hand = DemoHand(env._scene, env.object_actor, mesh, self.cfg.hand)
            self.hand.place(self.path.pose(0.0))
            env.extra_visuals["demo_hand"] = (mesh, lambda: self.hand.pose)
        # A person demonstrates with the robot parked at home: it is part of the background.
        background = env.background_depth(robot=self.human)
        self.listener = lambda: self.hand_log.append((env.elapsed_s, self.hand_pose()))
        env.control_listeners.append(self.listener)
        try:
            with CameraSampler(env, extra=lambda: (self.current_phase(), self.hand_pose())) as sampler:
                outcome = self._human() if self.human else self._teleop()
        finally:
            env.control_listeners.remove(self.listener)
        self.sampler, self.background = sampler, background
        return outcome

    def _human(self) -> dict:
        env, path = self.env, self.path
        dt = 1.0 / env.task.cell.control_hz
        q, opening = env.agent.arm_qpos(), env.agent.spec.half_stroke_m
        events = list(path.events)
        steps = int(np.ceil(path.duration / dt))
        for k in range(steps):
            t = env.elapsed_s
            while events and events[0][0] <= t + 1e-9:
                _, name = events.pop(0)
                self.hand.grasp() if name == "grasp" else self.hand.release()
            self.phase = path.segment_at(t).label
            self.hand.move_to(path.pose(t + dt))
            env.command(q, opening)
        for _, name in events:
            self.hand.grasp() if name == "grasp" else self.hand.release()
        self.phase = "release"
        env.hold(env.task.settle_s)
        ok, reason = env.verdict()
        return dict(success=bool(ok), failure_reason=reason)

    def _teleop(self) -> dict:
        from yodo.sim.oracle import Oracle, OracleConfig

        oracle = Oracle(self.env, OracleConfig(seed=self.seed))
        self.current_phase = lambda: oracle.phase  # the oracle names its phase as it goes
        result = oracle.run()
        self.current_phase = lambda: self.phase
        return dict(success=result["success"], failure_reason=result["failure_reason"])


def record(cfg: RecordDemoConfig) -> dict:
    from yodo.sim.oracle_stage import make_env
    from yodo.sim.tasks.base import load_manifest

    validate(cfg)
    env = make_env(cfg.task, assets_dir=cfg.assets_dir)
    _, manifest = load_manifest(cfg.assets_dir, env.category)
    instance = pick_instance(manifest, cfg.instance, cfg.seed, env.category)
    failures = []
    t0 = time.perf_counter()
    for attempt in range(cfg.attempts):
        seed = cfg.seed + attempt
        log.info("recording %s %s with %s, seed %d", cfg.task, cfg.strategy, instance, seed)
        run = _Run(env, cfg, seed, instance)
        outcome = run.run()
        if outcome["success"]:
            break
        failures.append(f"seed {seed}: {outcome['failure_reason']}")
        log.warning("the demonstration failed its task's check (%s); trying the next seed",
                    outcome["failure_reason"])
    else:
        raise YodoError(f"no successful {cfg.task} {cfg.strategy} demonstration of {instance} in "
                        f"{cfg.attempts} attempts ({'; '.join(failures)}); a demo must succeed")
    wall_s = time.perf_counter() - t0
    return _save(cfg, env, run, instance, seed, failures, wall_s)


def _save(cfg, env, run: _Run, instance: str, seed: int, failures: list, wall_s: float) -> dict:
    s = run.sampler
    gray, depth = s.images()
    rec = env.episode.receptacle
    meta = dict(task=cfg.task, strategy=cfg.strategy,
                demonstrator="human" if run.human else "robot", object=instance,
                category=env.category, receptacle=rec["name"], receptacle_kind=rec["kind"],
                rate_hz=float(env.task.camera.rate_hz),
                clearance_mm=cfg.clearance_mm if cfg.task == "gear_insertion" else None)
    teleop = {}
    if not run.human:
        teleop = dict(arm_q=s.column("arm_q"), opening_m=s.column("opening_m").astype(float),
                      opening_cmd_m=s.column("opening_cmd_m").astype(float))
    first = s.rows[0]
    video = DemoVideo(meta=meta, intrinsics=first.frame.intrinsics,
                      world_T_camera=np.asarray(first.frame.world_T_camera, np.float64),
                      background=stored_depth(run.background), gray=gray,
                      depth=depth, t=s.column("t").astype(np.float64), **teleop)
    out = Path(cfg.out_dir)
    truth = dict(object_pose=s.column("object_pose"),
                 receptacle_pose=env.receptacle_pose,
                 hand_pose=np.stack([r.extra[1] for r in s.rows]),
                 phase=np.asarray([r.extra[0] for r in s.rows]).astype(str),
                 mask0=first.object_mask,
                 visible_px=np.asarray([int(r.object_mask.sum()) for r in s.rows]),
                 control_t=np.asarray([t for t, _ in run.hand_log]),
                 control_hand_pose=np.stack([T for _, T in run.hand_log]),
                 success=np.array(True), seed=np.array(seed))
    summary = dict(task=cfg.task, strategy=cfg.strategy, object=instance, seed=seed,
                   failed_attempts=failures, frames=len(video), sim_s=float(video.t[-1]),
                   wall_s=wall_s, success=True,
                   motion=motion_stats(truth["control_t"], truth["control_hand_pose"],
                                       run.path.segments if run.human else None))
    write_npz(out / "ground_truth.npz", **truth)
    video.save(out / "video.npz")
    atomic_write_json(out / "record.json", summary)
    return summary


def motion_stats(t: np.ndarray, hand: np.ndarray, segments) -> dict:
    """The hand's motion as measured on its true path: tremor (the 6-14 Hz band of its position
    and orientation) and the speeds of its segments."""
    from scipy.signal import butter, sosfiltfilt
    from scipy.spatial.transform import Rotation

    rate = 1.0 / float(np.median(np.diff(t)))
    sos = butter(4, [6.0, 14.0], btype="bandpass", fs=rate, output="sos")
    pos = sosfiltfilt(sos, hand[:, :3, 3], axis=0)
    rot = Rotation.from_matrix(hand[:, :3, :3])
    rotvec = (rot[0].inv() * rot).as_rotvec()
    ang = sosfiltfilt(sos, np.unwrap(rotvec, axis=0), axis=0)
    tremor_mm = np.linalg.norm(pos, axis=1) * 1e3
    tremor_deg = np.degrees(np.linalg.norm(ang, axis=1))
    speed = np.linalg.norm(np.diff(hand[:, :3, 3], axis=0), axis=1) * rate
    out = dict(tremor_mm_rms=float(np.sqrt(np.mean(tremor_mm**2))),
               tremor_mm_p95=float(np.percentile(tremor_mm, 95)),
               tremor_deg_rms=float(np.sqrt(np.mean(tremor_deg**2))),
               peak_speed_m_s=float(speed.max()))
    if segments:
        peaks = {}
        for seg in segments:
            if seg.speed == "pause":
                continue
            sel = (t[1:] >= seg.t0) & (t[1:] < seg.t1)
            if sel.any():
                peaks.setdefault(seg.speed, []).append(float(speed[sel].max()))
        out["segment_peak_speed_m_s"] = {k: [round(v, 4) for v in vs] for k, vs in peaks.items()}
    return out


def run_stage(cfg: RecordDemoConfig) -> None:
    summary = record(cfg)
    m = summary["motion"]
    print(f"record-demo: {cfg.task} {cfg.strategy} with {summary['object']} (seed "
          f"{summary['seed']}): {summary['frames']} frames, {summary['sim_s']:.1f} s simulated in "
          f"{summary['wall_s']:.0f} s; tremor {m['tremor_mm_rms']:.2f} mm rms -> {cfg.out_dir}")
