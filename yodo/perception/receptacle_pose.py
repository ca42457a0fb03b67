"""A receptacle's pose from one depth image, by model-based fitting (its CAD model is known).

1. The table: the dominant plane of the scene (RANSAC, `segmentation.fit_plane`), or given.
2. Candidates: points above the table, clustered (DBSCAN); the receptacle's cluster is the one
   nearest `near_world` if given, else the one whose footprint best matches the receptacle's.
3. Initial pose: z along the table normal, origin at the cluster's centroid dropped onto the
   table, yaw from the cluster's principal axis on the table (matters only for the tray).
4. Refinement: coarse-to-fine point-to-plane ICP (Open3D, Tukey-robust) of the cluster against
   dense samples of the receptacle mesh, from each yaw start (the tray's 4 quarter turns);
   the best-fitting start wins.

Symmetry: shafts and platforms are solids of revolution about z, so only their tilt is defined;
the tray (box with walls) is symmetric under a half turn about z. Its spring (on the -x inner end
wall, `receptacles.spring_spec`) is a physics element, not part of the tray's mesh, and far too
small to fix the half turn from depth alone, so the tray's yaw is returned modulo 180 deg: of the
two equivalent poses, the one whose x axis is nearest `yaw_hint_world` (a world direction, e.g.
the cell layout's known spring side), else the one with x pointing away from the camera
(a deterministic choice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

from yodo.errors import require
from yodo.observation import Frame
from yodo.perception.cloud import (PerceptionError, backproject, check_depth, invert, o3d_cloud,
                                   transform)
from yodo.perception.segmentation import SegmentationConfig, cluster, fit_plane

reg = o3d.pipelines.registration
KINDS = ("shaft", "platform", "battery_tray")


@dataclass
class ReceptacleFitConfig:
    above_table_m: float = 0.0015  # candidate points stand at least this high above the table
    model_samples: int = 6000
    icp_distances_m: tuple[float, ...] = (0.008, 0.003, 0.001)
    icp_iterations: int = 30
    max_points: int = 6000
    seed: int = 0


def validate(cfg: ReceptacleFitConfig, prefix: str = "receptacle_fit") -> None:
    require(cfg.above_table_m >= 0, f"{prefix}.above_table_m", "must be >= 0")
    require(cfg.model_samples >= 100, f"{prefix}.model_samples", "must be >= 100")
    require(len(cfg.icp_distances_m) > 0 and all(d > 0 for d in cfg.icp_distances_m),
            f"{prefix}.icp_distances_m", "needs at least one positive distance")


@dataclass
class ReceptaclePose:
    world_T_receptacle: np.ndarray
    fitness: float  # fraction of the cluster's points within the last ICP distance of the model
    rmse_m: float
    points: int


def symmetric_errors(T_est: np.ndarray, T_gt: np.ndarray, kind: str) -> tuple[float, float]:
    """(translation mm of the origin, rotation deg) modulo the receptacle's symmetry."""
    te = 1e3 * float(np.linalg.norm(T_est[:3, 3] - T_gt[:3, 3]))
    if kind in ("shaft", "platform"):
        c = float(np.clip(T_est[:3, 2] @ T_gt[:3, 2], -1, 1))
        return te, math.degrees(math.acos(c))
    best = 180.0
    for flip in (0.0, math.pi):
        Rz = trimesh.transformations.rotation_matrix(flip, (0, 0, 1))[:3, :3]
        R = T_gt[:3, :3].T @ T_est[:3, :3] @ Rz
        best = min(best, math.degrees(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
    return te, best


def _model_cloud(mesh: trimesh.Trimesh, n: int, seed: int) -> o3d.geometry.PointCloud:
    pts, face = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return o3d_cloud(np.asarray(pts), np.asarray(mesh.face_normals[face]))


def _frame_on_plane(plane: np.ndarray, origin: np.ndarray, x_dir: np.ndarray) -> np.ndarray:
    z = plane[:3] / np.linalg.norm(plane[:3])
    x = x_dir - (x_dir @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    T[:3, 3] = origin - (plane[:3] @ origin + plane[3]) * z
    return T


def estimate_receptacle_pose(frame: Frame, mesh: trimesh.Trimesh, kind: str, *,
                             near_world=None, plane: np.ndarray | None = None,
                             yaw_hint_world=None, cfg: ReceptacleFitConfig | None = None,
                             segmentation: SegmentationConfig | None = None) -> ReceptaclePose:
    """world_T_receptacle of a receptacle standing on the table, from frame's depth."""
    cfg = cfg or ReceptacleFitConfig()
    validate(cfg)
    seg = segmentation or SegmentationConfig()
    if kind not in KINDS:
        raise PerceptionError(f"unknown receptacle kind {kind!r}; expected one of {KINDS}")
    K = frame.intrinsics
    pts, _ = backproject(check_depth(frame.depth, K), K)
    if len(pts) == 0:
        raise PerceptionError("depth image has no valid pixels")
    world = transform(np.asarray(frame.world_T_camera, np.float64), pts)
    if plane is None:
        plane = fit_plane(world, seg.plane_distance_m, seg.plane_iterations, seg.plane_sample,
                          seg.seed)
    height = world @ plane[:3] + plane[3]
    extent = mesh.bounds[1] - mesh.bounds[0]
    cand = world[(height > cfg.above_table_m) & (height < extent[2] + 0.01)]
    labels = cluster(cand, seg)
    if labels.max(initial=-1) < 0:
        raise PerceptionError("nothing stands on the table")
    clusters = [cand[labels == c] for c in range(int(labels.max()) + 1)]
    if near_world is not None:
        p = np.asarray(near_world, np.float64)
        pick = min(clusters, key=lambda c: float(np.min(np.linalg.norm(c - p, axis=1))))
    else:
        foot = float(np.hypot(extent[0], extent[1]))

        def mismatch(c):
            span = float(np.linalg.norm(np.ptp(c[:, :2], axis=0)))
            return abs(span - foot)

        pick = min(clusters, key=mismatch)
    rng = np.random.default_rng(cfg.seed)
    if len(pick) > cfg.max_points:
        pick = pick[rng.choice(len(pick), cfg.max_points, replace=False)]
    centroid = pick.mean(0)
    flat = pick - centroid
    flat -= np.outer(flat @ plane[:3], plane[:3])
    main = np.linalg.svd(flat, full_matrices=False)[2][0]
    yaws = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi) if kind == "battery_tray" else (0.0,)
    model = _model_cloud(mesh, cfg.model_samples, cfg.seed)
    src_world = o3d_cloud(pick)
    best = None
    for yaw in yaws:
        R = trimesh.transformations.rotation_matrix(yaw, plane[:3])[:3, :3]
        init_world_T_r = _frame_on_plane(plane, centroid, R @ main)
        # The visible side biases the centroid towards the camera: ICP's coarse stage absorbs it.
        T = invert(init_world_T_r)  # receptacle_T_world: moves the cluster into the model frame
        res = None
        for d in cfg.icp_distances_m:
            res = reg.registration_icp(
                src_world, model, d, T,
                reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=max(d / 2, 5e-4))),
                reg.ICPConvergenceCriteria(max_iteration=cfg.icp_iterations))
            T = np.asarray(res.transformation)
        score = (res.fitness, -res.inlier_rmse)
        if best is None or score > best[0]:
            best = (score, T, res)
    _, T, res = best
    world_T_r = invert(T)
    if kind == "battery_tray":
        x = world_T_r[:3, 0]
        if yaw_hint_world is not None:
            flip = x @ np.asarray(yaw_hint_world, np.float64) < 0
        else:
            away = world_T_r[:3, 3] - np.asarray(frame.world_T_camera)[:3, 3]
            flip = x @ away < 0
        if flip:
            world_T_r = world_T_r @ np.diag([-1.0, -1.0, 1.0, 1.0])
    return ReceptaclePose(world_T_r, float(res.fitness), float(res.inlier_rmse), len(pick))


def spring_end_first(points_world: np.ndarray, world_T_tray: np.ndarray, tray: dict) -> np.ndarray:
    """Of the tray's two poses a half turn apart, the one with its spring (the coil and plate
    that take a cell's negative end, on the -x inner end wall) at -x: the end of the cavity that
    holds more of the scene's points above the floor, within the spring's free length of its end
    wall. points_world: the scene without the robot and the object to be placed.

    tray: the tray's manifest parameters (inner_length_mm, floor_thickness_mm, and the spring's
    anchor_m, outer_diameter_m and free_length_m)."""
    MM = 1e-3
    spring = tray["spring"]
    half_l = tray["inner_length_mm"] / 2 * MM
    radius, height = spring["outer_diameter_m"] / 2, spring["anchor_m"][2]
    reach = spring["free_length_m"]
    p = transform(invert(world_T_tray), np.asarray(points_world, np.float64))
    # Where the coil is at rest (it stands above the walls), a millimetre clear of the floor.
    inside = ((np.abs(p[:, 1]) < radius + MM) & (p[:, 2] > tray["floor_thickness_mm"] * MM + MM)
              & (np.abs(p[:, 2] - height) < radius + MM))
    near = inside & (p[:, 0] < -half_l + reach) & (p[:, 0] > -half_l)
    far = inside & (p[:, 0] > half_l - reach) & (p[:, 0] < half_l)
    if far.sum() > near.sum():
        return world_T_tray @ np.diag([-1.0, -1.0, 1.0, 1.0])
    return world_T_tray
