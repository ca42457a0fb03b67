"""`yodo bench camera`: time the simulated camera on a cell-sized scene, on one core.

Scene: a 1.2 x 0.8 m table (top at z = 0), a Kuka iiwa from pybullet_data posed by forward
kinematics and reaching into the workspace, a ~4k-triangle gear stand-in held below its flange,
and a shaft on the table; the camera is 0.8 m from the workspace looking down at 45 degrees.
Every frame the arm and the gear move; only render() is timed.

Args are key=value strings: frames=N (timed frames, default 30), warmup=N (untimed, default 1:
the first frame pays for the static cache), and any CameraConfig field (width=320, seed=3, ...).
"""

from __future__ import annotations

import dataclasses
import os
import time
from contextlib import contextmanager

import numpy as np
import trimesh

from yodo.bench.options import parse
from yodo.robot.kinematics import RobotModel
from yodo.sim.camera import CameraConfig, look_at, make_camera

TARGET = np.array([0.1, 0.0, 0.05])  # workspace centre on the table
ROBOT_BASE = np.array([-0.55, 0.0, 0.0])
Q0 = np.array([0.0, 1.0, 0.0, -1.3, 0.0, 0.8, 0.0])  # flange ~0.24 m above TARGET


def _parse(args: list[str]) -> tuple[dict, CameraConfig]:
    camera_defaults = {f.name: getattr(CameraConfig(), f.name) for f in dataclasses.fields(CameraConfig)}
    opts, cam = parse(args, {"frames": 30, "warmup": 1}, {"frames": 1, "warmup": 0}, camera_defaults)
    return opts, CameraConfig(**cam)


def _gear() -> trimesh.Trimesh:
    # Stand-in for the real gear: a 50 mm ring, 512 sections -> 4096 triangles.
    return trimesh.creation.annulus(r_min=0.004, r_max=0.025, height=0.008, sections=512)


def _pose(t, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = trimesh.transformations.euler_matrix(*rpy)
    T[:3, 3] = t
    return T


def build_scene(cfg: CameraConfig):
    """The bench scene: (camera, kuka, triangle count)."""
    cam = make_camera(cfg)
    table = trimesh.creation.box(extents=(1.2, 0.8, 0.05))
    cam.add_actor("table", table, albedo=0.45, static=True)
    cam.set_pose("table", _pose((0.0, 0.0, -0.025)))
    shaft = trimesh.creation.cylinder(radius=0.004, height=0.06, sections=64)
    cam.add_actor("shaft", shaft, albedo=0.7, static=True)
    cam.set_pose("shaft", _pose(TARGET + (0.05, -0.08, -0.02)))
    kuka = RobotModel(world_T_base=_pose(ROBOT_BASE))
    for link in kuka.links:
        cam.add_actor(link.name, link.mesh, albedo=0.8)
    gear = _gear()
    cam.add_actor("gear", gear, albedo=0.6)
    triangles = sum(len(m.faces) for m in [table, shaft, gear, *(link.mesh for link in kuka.links)])
    az, el, dist = np.radians(-60.0), np.radians(45.0), 0.8
    eye = TARGET + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    cam.set_camera_pose(look_at(eye, TARGET))
    return cam, kuka, triangles


def _move(cam, kuka: RobotModel, k: int) -> None:
    t = 0.1 * k  # 10 Hz frames
    q = Q0 + 0.15 * np.sin(0.8 * t + np.arange(7))
    links = {link.name: T for link, T in zip(kuka.links, kuka.mesh_poses(q))}
    for name, T in links.items():
        cam.set_pose(name, T)
    flange = links["lbr_iiwa_link_7_0"]
    cam.set_pose("gear", flange @ _pose((0.0, 0.0, 0.09), (0.2 * np.sin(t), 0.0, t)))


@contextmanager
def _one_core():
    """Pin the process to one CPU, so numpy and Open3D cannot spread out behind our back."""
    if not hasattr(os, "sched_getaffinity"):
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def run(args: list[str]) -> dict:
    opts, cfg = _parse(list(args))
    cam, kuka, triangles = build_scene(cfg)
    times, cpu, rays, frags, coverage = [], [], [], [], []
    with _one_core():
        for k in range(opts["warmup"] + opts["frames"]):
            _move(cam, kuka, k)
            t0, c0 = time.perf_counter(), time.process_time()
            frame = cam.render(timestamp_s=0.1 * k)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            if k == 0:
                first = dt
            if k >= opts["warmup"]:
                times.append(dt)
                cpu.append(dc)
                rays.append(frame.meta.get("rays_cast", 0))
                frags.append(frame.meta.get("fragments", 0))
                seg = frame.segmentation
                coverage.append(float(np.mean(seg > 2)))  # ids 1, 2: table and shaft
    ms = 1e3 * np.asarray(times)
    return {
        "backend": cfg.backend,
        "width": cfg.width,
        "height": cfg.height,
        "frames": opts["frames"],
        "cores": 1,
        "triangles": int(triangles),
        "ms_per_frame": round(float(ms.mean()), 3),
        "ms_per_frame_min": round(float(ms.min()), 3),  # robust to a busy machine
        "ms_per_frame_p50": round(float(np.percentile(ms, 50)), 3),
        "ms_per_frame_p95": round(float(np.percentile(ms, 95)), 3),
        # CPU time of all the process's threads: ~ms_per_frame shows nothing ran on a 2nd core.
        "cpu_ms_per_frame": round(1e3 * float(np.mean(cpu)), 3),
        "ms_first_frame": round(1e3 * first, 3),
        "rays_per_frame": int(np.mean(rays)),
        "fragments_per_frame": int(np.mean(frags)),
        "moving_pixel_fraction": round(float(np.mean(coverage)), 4),
    }
