"""`yodo bench tracker`: the model-free tracker on synthetic RGBD sequences with ground truth.

Each sequence: one TEST gear or battery (manifest split "test"), 200 frames at 10 Hz from the
ray-casting camera with its default noise model (0.2 mm at 1 m depth noise, 1 % dropout, gray
noise), 0.6 m from the workspace looking down at 50 deg. The scene holds a table, the object's
receptacle and a clutter object. Motions, cycled over the sequences (what a manipulation makes):
  carry   - fingers close on the object on the table, lift, carry 0.25 m with a 90 deg turn and
            a 20 deg tilt, set down;
  rotate  - in hand: 180 deg about a horizontal axis (the hidden side comes into view), then
            back 90 deg about the vertical;
  insert  - in hand from 15 cm above and 5 cm beside the receptacle, a slow approach, then a
            slow descent with +-2 deg wiggles onto it;
  push    - on the table; a hand comes in, shoves it abruptly (6 cm and 30 deg in 0.4 s: up to
            2 cm per frame, "human dragging"), drags it on slowly, and leaves.
Occluders are camera actors: two finger boxes that approach and then move with the object
(carry, rotate, insert) and a palm-and-finger hand (push), hiding parts of the object.

Scoring, per frame after the first: translation error of the object-frame origin (on the symmetry
axis, at the bottom face: a point every z-rotation symmetry fixes), and rotation error modulo
rotations about the object's z axis (the angle between the true and estimated z axes); the
rotation error without symmetry is reported too. A sequence counts as lost if any frame reports
lost. Per sequence: the mean and worst errors, the frame of the worst rotation, and the frame the
track was lost at and why. Only the tracker's step() is timed, on one core (process pinned, cv2 and Open3D on one
thread), in wall time (hz) and in CPU time (cpu_hz: the same less what other processes on the
core took); rendering is not. The tracker is started from the ground-truth pose (NUNOCS's in the
method), the ground-truth mask of frame 0 and the object's box from the manifest (NUNOCS's
category-level box in the method); after that it reads only gray, depth and calibration.

Args (key=value): sequences=N (default 24), frames=M (default 200; the motions are scaled to
the sequence length), seed=S, assets=DIR (a folder holding gear/ and battery/ asset builds; by
default both are built into a temporary folder, ~10 s), and any TrackerConfig field (for
ablations: slide_weakness=1e-9 turns the slide search off, redetect_min_score=0.999 re-detection).
"""

from __future__ import annotations

import json
import math
import tempfile
import time
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from yodo.bench.options import bench_assets, parse
from yodo.errors import ConfigError
from yodo.sim.camera import CameraConfig, look_at, make_camera

RATE_HZ = 10.0
MOTIONS = ("carry", "rotate", "insert", "push")
WORKSPACE = np.array([0.0, 0.0, 0.0])


@dataclass
class BenchOptions:
    sequences: int = 24
    frames: int = 200
    seed: int = 0
    assets: str = ""


def _parse(args: list[str]):
    """(BenchOptions, TrackerConfig): bench keys, and any TrackerConfig field, validated."""
    from yodo.perception.tracker import TrackerConfig, validate

    bench = asdict(BenchOptions())
    tunable = {k: v for k, v in asdict(TrackerConfig()).items() if k not in bench}  # seed: bench's
    opts, tracker = parse(args, bench, {"sequences": 1, "frames": 10}, tunable)
    cfg = TrackerConfig(**tracker)
    validate(cfg, prefix="")
    return BenchOptions(**opts), cfg


# -- poses and motions ---------------------------------------------------------------------------
def pose(t=(0.0, 0.0, 0.0), R=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


def rot(axis, angle_rad) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(angle_rad, np.asarray(axis, float))[:3, :3]


def smooth(s: float) -> float:
    """Minimum-jerk 0 -> 1 profile on s in [0, 1] (clamped)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def phase(s: float, a: float, b: float) -> float:
    return smooth((s - a) / (b - a))


@dataclass
class ObjectSpec:
    name: str
    category: str
    mesh: trimesh.Trimesh
    bounds: np.ndarray  # (2, 3)
    radius: float  # about the z axis
    height: float  # along z
    receptacle: trimesh.Trimesh
    receptacle_top: float  # z of where the object's origin sits when seated


def rest_rotation(spec: ObjectSpec) -> np.ndarray:
    # Gears lie flat; a cell lies on its side (its z axis horizontal).
    return np.eye(3) if spec.category == "gear" else rot((1, 0, 0), math.pi / 2)


def rest_height(spec: ObjectSpec) -> float:
    return 0.0 if spec.category == "gear" else spec.radius


def object_path(spec: ObjectSpec, motion: str, s: float, rng_params: dict) -> np.ndarray:
    """world_T_object at phase s in [0, 1]."""
    R0 = rot((0, 0, 1), rng_params["yaw0"]) @ rest_rotation(spec)
    start = np.array([-0.08, -0.04, rest_height(spec)]) + rng_params["offset"]
    if motion == "carry":
        lift, move, down = phase(s, 0.1, 0.3), phase(s, 0.3, 0.7), phase(s, 0.7, 0.9)
        p = start + np.array([0.25 * move, 0.08 * move, 0.12 * (lift - down)])
        R = rot((0, 0, 1), math.pi / 2 * move) @ rot((1, 0, 0), math.radians(20) * (
            phase(s, 0.3, 0.5) - phase(s, 0.5, 0.7))) @ R0
        return pose(p, R)
    if motion == "rotate":
        held = start + np.array([0.05, 0.0, 0.12])
        a, b = phase(s, 0.05, 0.65), phase(s, 0.65, 0.95)
        axis = (math.cos(rng_params["yaw0"]), math.sin(rng_params["yaw0"]), 0.0)
        R = rot((0, 0, 1), -math.pi / 2 * b) @ rot(axis, math.pi * a) @ R0
        p = held + np.array([0.03 * math.sin(2 * math.pi * s), 0.02 * s, 0.0])
        return pose(p, R)
    if motion == "insert":
        seat = np.array([0.06, 0.05, spec.receptacle_top])
        above = seat + np.array([0.05, 0.0, 0.15])
        hover = seat + np.array([0.0, 0.0, 0.03 + spec.height])
        a, b = phase(s, 0.0, 0.45), phase(s, 0.5, 0.95)
        p = above + (hover - above) * a + (seat - hover) * b
        wig = math.radians(2.0) * math.sin(6 * math.pi * s) * (1 - b)
        R_up = np.eye(3)  # inserted upright: the z axis along the shaft / platform normal
        R = rot((1, 0, 0), wig) @ rot((0, 0, 1), rng_params["yaw0"]) @ R_up
        return pose(p, R)
    if motion == "push":
        shove, drag = phase(s, 0.35, 0.37), phase(s, 0.37, 0.6)
        d = np.array([math.cos(rng_params["push_dir"]), math.sin(rng_params["push_dir"]), 0.0])
        p = start + d * (0.06 * shove + 0.04 * drag)
        R = rot((0, 0, 1), math.radians(30) * shove + math.radians(10) * drag) @ R0
        return pose(p, R)
    raise ValueError(motion)


FINGER = (0.006, 0.012, 0.03)  # thickness (across the grasp), width, length (m)


def finger_meshes(spec: "ObjectSpec") -> list[trimesh.Trimesh]:
    """Parallel-gripper fingers along their approach axis: a gear's z (from above), a cell's y
    (from the side: the cell lies on its side)."""
    t, w, length = FINGER
    ext = (t, w, length) if spec.category == "gear" else (t, length, w)
    return [trimesh.creation.box(extents=ext) for _ in range(2)]


PALM = (0.02, 0.07, 0.06)  # thickness (along the push), width, height (m)
HAND_FINGER_RADIUS = 0.008


def hand_meshes() -> list[trimesh.Trimesh]:
    palm = trimesh.creation.box(extents=PALM)
    finger = trimesh.creation.capsule(height=0.05, radius=HAND_FINGER_RADIUS)
    return [palm, finger]


def occluder_poses(spec: ObjectSpec, motion: str, s: float, T_obj: np.ndarray,
                   rng_params: dict) -> list[np.ndarray]:
    """World poses of the occluders at phase s (fingers or the hand)."""
    if motion == "push":
        d = np.array([math.cos(rng_params["push_dir"]), math.sin(rng_params["push_dir"]), 0.0])
        yaw = math.atan2(d[1], d[0])
        # The hand stands behind the object along the push, approaches, pushes, retreats. Its
        # palm stops 2 mm short of the object's own surface (how far the object reaches towards
        # it at this pose, not a radius: a cell lying along the push reaches much further), and
        # its finger lies over the object's top: nothing of the hand is ever inside the object.
        approach = 1.0 - phase(s, 0.15, 0.34) + phase(s, 0.62, 0.8) * 2.0
        v = trimesh.transform_points(spec.mesh.vertices, T_obj)
        c = 0.5 * (v.min(axis=0) + v.max(axis=0))
        c[2] = 0.0
        reach = float(((v - c) @ -d).max())
        gap = reach + PALM[0] / 2 + 0.002 + 0.12 * approach
        palm = pose(c - d * gap + np.array([0, 0, 0.035]), rot((0, 0, 1), yaw))
        finger = pose(c - d * (gap - 0.02) + np.array([0.0, 0.0, v[:, 2].max() + HAND_FINGER_RADIUS + 0.002]),
                      rot((0, 0, 1), yaw) @ rot((1, 0, 0), math.pi / 2))
        return [palm, finger]
    # Fingers close from above in the first tenth (carry) or hold throughout.
    close = phase(s, 0.0, 0.1) if motion == "carry" else 1.0
    t, _, length = FINGER
    out = []
    for side in (-1.0, 1.0):
        # Fingers grip across the object's x axis, their tips reaching the object's middle:
        # beside a gear's rim, coming down its z; around a cell's body, coming along its y.
        x = side * (spec.radius + t / 2)
        if spec.category == "gear":
            approach = np.array([0.0, 0.0, 1.0])
            local = np.array([x, 0.0, spec.height / 2 + length / 2])
        else:
            approach = np.array([0.0, 1.0, 0.0])
            local = np.array([x, length / 2, spec.height / 2])
        local += 0.06 * (1.0 - close) * approach
        out.append(T_obj @ pose(local))
    return out


# -- scenes --------------------------------------------------------------------------------------
def load_specs(assets: Path) -> list[ObjectSpec]:
    """Every test instance of both categories with its receptacle (first listed for it)."""
    specs = []
    for category in ("gear", "battery"):
        root = assets / category
        manifest = json.loads((root / "manifest.json").read_text())
        for inst in manifest["instances"]:
            if inst["split"] != "test":
                continue
            mesh = trimesh.load(root / inst["mesh"], force="mesh")
            rec = next(r for r in manifest["receptacles"] if r["for_instance"] == inst["name"]
                       and r["kind"] in ("shaft", "platform"))
            rmesh = trimesh.load(root / rec["mesh"], force="mesh")
            b = np.asarray(inst["bounds_m"], float)
            top = float(rec["params"]["base_height_mm"]) * 1e-3 if rec["kind"] == "shaft" \
                else float(rmesh.bounds[1][2])
            specs.append(ObjectSpec(inst["name"], category, mesh, b,
                                    float(np.abs(b[:, :2]).max()), float(b[1, 2] - b[0, 2]),
                                    rmesh, top))
    return specs


def camera_pose() -> np.ndarray:
    target = WORKSPACE + (0.0, 0.0, 0.04)
    el, az, dist = math.radians(50), math.radians(-70), 0.6
    eye = target + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                    math.sin(el)])
    return look_at(eye, target)


def make_sequence(spec: ObjectSpec, motion: str, frames: int, seed: int,
                  clutter: trimesh.Trimesh | None = None):
    """Render one sequence: (frames, ground-truth poses, background depth)."""
    rng = np.random.default_rng(seed)
    params = {"yaw0": float(rng.uniform(-math.pi, math.pi)),
              "offset": np.array([*rng.uniform(-0.02, 0.02, 2), 0.0]),
              "push_dir": float(rng.uniform(-0.6, 0.6))}
    cam = make_camera(CameraConfig(seed=seed))
    cam.set_camera_pose(camera_pose())
    cam.add_actor("table", trimesh.creation.box(extents=(1.2, 0.8, 0.05)), albedo=0.45,
                  static=True)
    cam.set_pose("table", pose((0.0, 0.0, -0.025)))
    cam.add_actor("receptacle", spec.receptacle, albedo=0.7, static=True)
    cam.set_pose("receptacle", pose((0.06, 0.05, 0.0)))
    if clutter is not None:
        cam.add_actor("clutter", clutter, albedo=0.55, static=True)
        cam.set_pose("clutter", pose((-0.12, 0.09, 0.0), rot((0, 0, 1), 0.7)))
    background = cam.render(0.0).depth
    cam.add_actor("object", spec.mesh, albedo=0.62)
    occl = hand_meshes() if motion == "push" else finger_meshes(spec)
    for i, m in enumerate(occl):
        cam.add_actor(f"occluder{i}", m, albedo=0.35)
    out, gt = [], []
    for k in range(frames):
        s = k / (frames - 1)
        T = object_path(spec, motion, s, params)
        cam.set_pose("object", T)
        for i, To in enumerate(occluder_poses(spec, motion, s, T, params)):
            cam.set_pose(f"occluder{i}", To)
        out.append(cam.render(k / RATE_HZ))
        gt.append(T)
    return out, gt, background, cam.actor_ids()["object"]


# -- scoring -------------------------------------------------------------------------------------
def pose_errors(T_est: np.ndarray, T_gt: np.ndarray) -> tuple[float, float, float]:
    """(translation mm of the origin, rotation deg modulo z symmetry, rotation deg full)."""
    te = 1e3 * float(np.linalg.norm(T_est[:3, 3] - T_gt[:3, 3]))
    cz = float(np.clip(T_est[:3, 2] @ T_gt[:3, 2], -1.0, 1.0))
    c = (np.trace(T_gt[:3, :3].T @ T_est[:3, :3]) - 1.0) / 2.0
    return te, math.degrees(math.acos(cz)), math.degrees(math.acos(float(np.clip(c, -1, 1))))


def track_sequence(frames, gt, background, object_id, bounds, cfg=None):
    """Run the tracker over a rendered sequence: per-frame errors, step seconds (wall, CPU),
    lost flags and results."""
    from yodo.perception.tracker import Tracker

    tracker = Tracker(cfg, background_depth=background)
    mask0 = frames[0].segmentation == object_id  # the stand-in for NUNOCS's mask at frame 0
    tracker.start(frames[0], mask0, gt[0], bounds=(bounds[0], bounds[1]))
    errs, times, lost, results = [], [], [], []
    for f, T in zip(frames[1:], gt[1:]):
        t0, c0 = time.perf_counter(), time.process_time()
        res = tracker.step(f)
        times.append((time.perf_counter() - t0, time.process_time() - c0))
        errs.append(pose_errors(res.pose, T))
        lost.append(res.lost)
        results.append(res)
    return np.asarray(errs), np.asarray(times), np.asarray(lost), results


def _clutter(specs: list[ObjectSpec], spec: ObjectSpec) -> trimesh.Trimesh:
    other = [s for s in specs if s.category != spec.category]
    # crc32, not hash(): str hashes are salted per process, which made the scenes differ per run.
    return other[zlib.crc32(spec.name.encode()) % len(other)].mesh if other else spec.mesh


def run(args: list[str]) -> dict:
    """suite=synthetic (the default: these sequences) or suite=cell (`yodo.bench.tracker_cell`)."""
    import cv2

    from yodo.bench.camera import _one_core

    suite = [a.partition("=")[2] for a in args if a.startswith("suite=")]
    if suite and suite[-1] == "cell":
        from yodo.bench.tracker_cell import run as run_cell

        return run_cell(args)
    if suite and suite[-1] != "synthetic":
        raise ConfigError("suite", f"must be 'synthetic' or 'cell', got {suite[-1]!r}")
    args = [a for a in args if not a.startswith("suite=")]
    opts, tracker_cfg = _parse(list(args))
    with tempfile.TemporaryDirectory() as tmp:
        assets = bench_assets(opts.assets, tmp)
        specs = load_specs(assets)
    if not specs:
        raise ConfigError("assets", f"no test instances under {assets}")
    cv2.setNumThreads(1)
    rows, all_err, all_t = [], [], []
    with _one_core():
        for n in range(opts.sequences):
            spec = specs[n % len(specs)]
            motion = MOTIONS[n % len(MOTIONS)]
            seed = opts.seed * 1000 + n
            frames, gt, bg, oid = make_sequence(spec, motion, opts.frames, seed,
                                                clutter=_clutter(specs, spec))
            err, dt, lost, results = track_sequence(frames, gt, bg, oid, spec.bounds,
                                                    tracker_cfg)
            all_err.append(err)
            all_t.append(dt)
            first_lost = int(np.argmax(lost)) if lost.any() else None
            rows.append({"object": spec.name, "motion": motion, "seed": seed,
                         "trans_err_mm_mean": round(float(err[:, 0].mean()), 3),
                         "trans_err_mm_max": round(float(err[:, 0].max()), 3),
                         "rot_err_deg_mean": round(float(err[:, 1].mean()), 3),
                         "rot_err_deg_max": round(float(err[:, 1].max()), 3),
                         # the worst frame, to look at (frame 0 is the start)
                         "rot_err_deg_max_at": int(np.argmax(err[:, 1])) + 1,
                         "lost": bool(lost.any()),
                         "lost_at": None if first_lost is None else first_lost + 1,
                         "lost_reason": "" if first_lost is None else results[first_lost].reason})
    err = np.concatenate(all_err)
    dt = np.concatenate(all_t)
    return {
        "suite": "synthetic",
        "sequences": opts.sequences,
        "frames_per_sequence": opts.frames,
        "rate_hz": RATE_HZ,
        "trans_err_mm_mean": round(float(err[:, 0].mean()), 3),
        "trans_err_mm_p95": round(float(np.percentile(err[:, 0], 95)), 3),
        "rot_err_deg_mean": round(float(err[:, 1].mean()), 3),
        "rot_err_deg_p95": round(float(np.percentile(err[:, 1], 95)), 3),
        "rot_err_full_deg_mean": round(float(err[:, 2].mean()), 3),
        "lost_tracks": int(sum(r["lost"] for r in rows)),
        "hz": round(float(1.0 / dt[:, 0].mean()), 1),
        "ms_per_frame": round(1e3 * float(dt[:, 0].mean()), 3),
        "ms_per_frame_p95": round(1e3 * float(np.percentile(dt[:, 0], 95)), 3),
        # CPU time on the pinned core: what the tracker costs, without the time other processes
        # sharing that core took from it (wall time counts both).
        "cpu_hz": round(float(1.0 / dt[:, 1].mean()), 1),
        "cpu_ms_per_frame": round(1e3 * float(dt[:, 1].mean()), 3),
        "cores": 1,
        "per_sequence": rows,
    }
