"""Scene segmentation without the object's model (paper Sec. IV-B): what is left of a depth image
after removing the static background, the table plane and the robot's own body, clustered.

1. Background subtraction: a pixel whose depth agrees with a reference depth image of the scene
   without the object (same camera pose) is background. Pixels missing in the reference keep
   their point: something may now stand where the sensor saw nothing.
2. Plane removal: the dominant plane of the whole scene (the table), found by RANSAC on a seeded
   subsample, or given; points on it or below it go. The plane is fitted on the full scene, not
   on what survives step 1, whose largest plane could be an object's face.
3. Robot self-filter: the arm's model is known, so points within a margin of its link meshes,
   posed by forward kinematics (`yodo.robot.kinematics`), are the robot's.
4. DBSCAN (Open3D) on a voxel-thinned copy of the remaining points; every point takes the label
   of its nearest thinned point. Clusters are returned largest first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from yodo.errors import require
from yodo.observation import Frame
from yodo.perception.cloud import (PerceptionError, backproject, check_depth, o3d_cloud,
                                   transform, voxel_indices)

NTHREADS = 1


@dataclass
class SegmentationConfig:
    # A point nearer to the reference depth than this (relative to depth, plus noise floor) is
    # background: 3 mm + 0.5 % of the depth covers the sensor noise at 1.5 m many times over.
    background_tol_m: float = 0.003
    background_tol_rel: float = 0.005
    remove_plane: bool = True
    plane_distance_m: float = 0.002  # points closer to the table plane are the table
    plane_iterations: int = 300
    plane_sample: int = 6000  # RANSAC runs on this many random valid points
    robot_margin_m: float = 0.008  # points within this of a robot link are the robot
    cluster_voxel_m: float = 0.002
    dbscan_eps_m: float = 0.006
    dbscan_min_points: int = 6
    min_cluster_points: int = 40  # smaller clusters (noise, fragments) are dropped
    seed: int = 0


def validate(cfg: SegmentationConfig, prefix: str = "segmentation") -> None:
    k = lambda name: f"{prefix}.{name}" if prefix else name  # noqa: E731
    for name in ("background_tol_m", "background_tol_rel", "robot_margin_m"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v >= 0, k(name), f"must be >= 0, got {v!r}")
    for name in ("plane_distance_m", "cluster_voxel_m", "dbscan_eps_m"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v > 0, k(name), f"must be > 0, got {v!r}")
    require(cfg.dbscan_eps_m > cfg.cluster_voxel_m, k("dbscan_eps_m"),
            f"must exceed cluster_voxel_m ({cfg.cluster_voxel_m}) or thinned points never link")
    for name in ("plane_iterations", "plane_sample", "dbscan_min_points", "min_cluster_points"):
        v = getattr(cfg, name)
        require(isinstance(v, int) and v > 0, k(name), f"must be a positive integer, got {v!r}")


@dataclass
class Segment:
    """One cluster: its image mask and its points in the camera and world frames."""

    mask: np.ndarray  # (H, W) bool
    pixels: np.ndarray  # (N,) flat pixel indices
    points_camera: np.ndarray  # (N, 3)
    points_world: np.ndarray  # (N, 3)

    @property
    def size(self) -> int:
        return int(self.pixels.size)


@dataclass
class SceneSegmentation:
    segments: list[Segment]  # largest first
    plane: np.ndarray | None  # (4,) world plane a x + b y + c z + d = 0, unit normal up-facing
    removed: dict = field(default_factory=dict)  # pixel counts per removal step


def fit_plane(points: np.ndarray, distance_m: float, iterations: int, sample: int,
              seed: int = 0) -> np.ndarray:
    """Dominant plane (a, b, c, d) of points by RANSAC, normal oriented to +z (world up)."""
    if len(points) < 3:
        raise PerceptionError("too few points to fit a plane")
    rng = np.random.default_rng(seed)
    sub = points if len(points) <= sample else points[rng.choice(len(points), sample, False)]
    o3d.utility.random.seed(seed)
    plane, inliers = o3d_cloud(sub).segment_plane(distance_m, 3, iterations)
    # Refit on the subsample's inliers by least squares: RANSAC's 3-point plane wobbles.
    p = sub[np.asarray(inliers)]
    c = p.mean(0)
    n = np.linalg.svd(p - c, full_matrices=False)[2][2]
    if n[2] < 0:
        n = -n
    return np.array([*n, -n @ c])


class RobotFilter:
    """Marks points within a margin of the robot's posed link meshes (distance to the surface)."""

    def __init__(self, robot):
        self.robot = robot

    def near_robot(self, points_world: np.ndarray, q, margin_m: float) -> np.ndarray:
        out = np.zeros(len(points_world), bool)
        if len(points_world) == 0:
            return out
        meshes = self.robot.posed_meshes(q)
        scene = o3d.t.geometry.RaycastingScene(nthreads=NTHREADS)
        cand = np.zeros(len(points_world), bool)
        for m in meshes:
            scene.add_triangles(o3d.core.Tensor(np.asarray(m.vertices, np.float32)),
                                o3d.core.Tensor(np.asarray(m.faces, np.uint32)))
            lo, hi = m.bounds[0] - margin_m, m.bounds[1] + margin_m
            cand |= np.all((points_world >= lo) & (points_world <= hi), axis=1)
        idx = np.flatnonzero(cand)
        if idx.size:
            d = scene.compute_distance(o3d.core.Tensor(points_world[idx].astype(np.float32)),
                                       nthreads=NTHREADS).numpy()
            out[idx[d < margin_m]] = True
        return out


def _background(depth: np.ndarray, reference: np.ndarray, idx: np.ndarray,
                cfg: SegmentationConfig) -> np.ndarray:
    ref = reference.reshape(-1)[idx]
    d = depth.reshape(-1)[idx]
    tol = cfg.background_tol_m + cfg.background_tol_rel * ref
    return (ref > 0) & (np.abs(d - ref) < tol)


def cluster(points: np.ndarray, cfg: SegmentationConfig) -> np.ndarray:
    """DBSCAN label per point (-1 noise), clusters numbered largest first."""
    if len(points) == 0:
        return np.empty(0, np.int64)
    keep = voxel_indices(points, cfg.cluster_voxel_m)
    thin = points[keep]
    labels = np.asarray(o3d_cloud(thin).cluster_dbscan(cfg.dbscan_eps_m, cfg.dbscan_min_points))
    dist, nn = cKDTree(thin).query(points, k=1, distance_upper_bound=cfg.dbscan_eps_m)
    full = np.full(len(points), -1, np.int64)
    hit = np.isfinite(dist)
    full[hit] = labels[nn[hit]]
    if not (full >= 0).any():  # all noise: no cluster at all
        return full
    counts = np.bincount(full[full >= 0])
    order = np.argsort(-counts, kind="stable")
    remap = np.full(len(counts), -1, np.int64)
    ok = counts[order] >= cfg.min_cluster_points
    remap[order[ok]] = np.arange(int(ok.sum()))
    return np.where(full >= 0, remap[np.maximum(full, 0)], -1)


def segment_scene(frame: Frame, *, background_depth: np.ndarray | None = None,
                  plane: np.ndarray | None = None, robot=None, q=None,
                  cfg: SegmentationConfig | None = None) -> SceneSegmentation:
    """Segment a frame into clusters of foreground points (the object, clutter, a hand, ...).

    background_depth: reference depth without the object, same camera pose, or None.
    plane: a known world table plane (a, b, c, d), or None to fit the dominant plane.
    robot, q: a `yodo.robot.kinematics.RobotModel` (world_T_base set) and its joint positions.
    Reads frame.depth, intrinsics and world_T_camera only; never frame.segmentation.
    """
    cfg = cfg or SegmentationConfig()
    validate(cfg)
    K = frame.intrinsics
    depth = check_depth(frame.depth, K)
    pts, idx = backproject(depth, K)
    if idx.size == 0:
        raise PerceptionError("depth image has no valid pixels")
    T = np.asarray(frame.world_T_camera, np.float64)
    world = transform(T, pts)
    keep = np.ones(idx.size, bool)
    removed = {}
    if background_depth is not None:
        bg = _background(depth, check_depth(background_depth, K), idx, cfg)
        removed["background"] = int(bg.sum())
        keep &= ~bg
    if cfg.remove_plane:
        if plane is None:
            plane = fit_plane(world, cfg.plane_distance_m, cfg.plane_iterations,
                              cfg.plane_sample, cfg.seed)
        # On the plane or below it (the plane faces up, towards where objects stand).
        on = world @ plane[:3] + plane[3] < cfg.plane_distance_m
        removed["plane"] = int((on & keep).sum())
        keep &= ~on
    if robot is not None:
        if q is None:
            raise PerceptionError("robot self-filtering needs the joint positions q")
        sel = np.flatnonzero(keep)
        near = RobotFilter(robot).near_robot(world[sel], q, cfg.robot_margin_m)
        removed["robot"] = int(near.sum())
        keep[sel[near]] = False
    sel = np.flatnonzero(keep)
    labels = cluster(world[sel], cfg)
    segments = []
    for c in range(int(labels.max(initial=-1)) + 1):
        s = sel[labels == c]
        mask = np.zeros(K.height * K.width, bool)
        mask[idx[s]] = True
        segments.append(Segment(mask.reshape(K.height, K.width), idx[s], pts[s], world[s]))
    return SceneSegmentation(segments, plane, removed)


def segment_object(frame: Frame, *, near_world=None, **kwargs) -> Segment:
    """The object's segment: the cluster nearest to near_world (a rough world position, e.g.
    where the object was last seen), or the largest one. PerceptionError if there is none."""
    scene = segment_scene(frame, **kwargs)
    if not scene.segments:
        raise PerceptionError("no foreground cluster left after background, plane and robot "
                              "removal")
    if near_world is None:
        return scene.segments[0]
    p = np.asarray(near_world, np.float64)
    return min(scene.segments,
               key=lambda s: float(np.min(np.linalg.norm(s.points_world - p, axis=1))))


def object_on_table(frame: Frame, *, max_size_m: float, max_height_m: float,
                    **kwargs) -> Segment:
    """The object's segment in a frame of the cell, as a method finds it on its first frame: of
    the clusters ``segment_scene`` leaves, the largest that could be the object, no more than
    max_size_m across and no higher than max_height_m above the table (a hand or an arm in
    view is larger, or higher). PerceptionError if none fits."""
    scene = segment_scene(frame, **kwargs)
    plane = scene.plane
    fits = []
    for seg in scene.segments:
        spread = float(np.linalg.norm(np.ptp(seg.points_world, axis=0)))
        above = seg.points_world @ plane[:3] + plane[3] if plane is not None else seg.points_world[:, 2]
        if spread <= max_size_m and above.max() <= max_height_m:
            fits.append(seg)
    if not fits:
        raise PerceptionError(f"the first frame shows no object on the table ({len(scene.segments)} "
                              f"clusters, none within {max_size_m * 1e3:.0f} mm across and "
                              f"{max_height_m * 1e3:.0f} mm high)")
    return max(fits, key=lambda s: s.size)
