"""Point-cloud plumbing shared by segmentation, receptacle fitting and tracking.

Depth images become (N, 3) float64 camera-frame points plus the flat pixel index of each, so a
cloud can always be turned back into an image mask. Rigid fits are closed form (Kabsch) inside a
small seeded RANSAC; Open3D does the heavier lifting (normals, ICP) on legacy point clouds.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from yodo.errors import YodoError
from yodo.geometry.similarity import sim3_matrix, umeyama
from yodo.observation import Intrinsics


class PerceptionError(YodoError):
    """Input that perception cannot work with (no depth, no points where some are required)."""


def check_depth(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """depth as float32 (H, W) with non-finite and negative readings set to 0 (missing)."""
    d = np.asarray(depth, dtype=np.float32)
    if d.shape != (intrinsics.height, intrinsics.width):
        raise PerceptionError(f"depth shape {d.shape} does not match the intrinsics "
                              f"({intrinsics.height}, {intrinsics.width})")
    bad = ~np.isfinite(d) | (d < 0)
    if bad.any():
        d = np.where(bad, np.float32(0), d)
    return d


def backproject(depth: np.ndarray, intrinsics: Intrinsics, pixels: np.ndarray | None = None):
    """Camera-frame points of the valid (depth > 0) pixels, and their flat pixel indices.

    pixels: optional flat indices to restrict to (e.g. a mask or a region of interest).
    """
    w = intrinsics.width
    flat = depth.reshape(-1)
    idx = np.flatnonzero(flat > 0) if pixels is None else pixels[flat[pixels] > 0]
    z = flat[idx].astype(np.float64)
    u, v = idx % w, idx // w
    pts = np.empty((idx.size, 3))
    pts[:, 0] = (u - intrinsics.cx) / intrinsics.fx * z
    pts[:, 1] = (v - intrinsics.cy) / intrinsics.fy * z
    pts[:, 2] = z
    return pts, idx


def roi_pixels(intrinsics: Intrinsics, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
    """Flat indices of the pixels of the inclusive rectangle [u0, u1] x [v0, v1] (clipped)."""
    u0, v0 = max(u0, 0), max(v0, 0)
    u1, v1 = min(u1, intrinsics.width - 1), min(v1, intrinsics.height - 1)
    if u0 > u1 or v0 > v1:
        return np.empty(0, np.int64)
    rows = np.arange(v0, v1 + 1)[:, None] * intrinsics.width
    return (rows + np.arange(u0, u1 + 1)[None, :]).reshape(-1)


HALF_TURN = np.diag([1.0, -1.0, -1.0, 1.0])  # a box turned over end for end, about its x axis


def project(points_cam: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(N, 2) pixel coordinates (u, v) of camera-frame points with z > 0."""
    z = points_cam[:, 2]
    return np.stack([intrinsics.fx * points_cam[:, 0] / z + intrinsics.cx,
                     intrinsics.fy * points_cam[:, 1] / z + intrinsics.cy], 1)


def transform(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:3, :3].T + T[:3, 3]


def invert(T: np.ndarray) -> np.ndarray:
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


def rigid(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) the nearest rigid transforms (rotations made orthonormal by SVD), float64: poses
    stored in float32 or composed many times drift past what the IK accepts."""
    T = np.array(T, np.float64)
    U, _, Vt = np.linalg.svd(T[..., :3, :3])
    d = np.sign(np.linalg.det(U @ Vt))
    U[..., :, 2] *= d[..., None]
    T[..., :3, :3] = U @ Vt
    T[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
    return T


def rotation_angle_deg(R: np.ndarray) -> float:
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def z_axis_angle_deg(R_pred: np.ndarray, R_true: np.ndarray, flip_symmetric: bool = False) -> float:
    """The rotation error modulo the rotations about z: the angle between the z axes, in [0, 180];
    modulo a flip as well (unsigned axes, [0, 90]) for a flip-symmetric instance."""
    c = float(np.clip(np.dot(R_pred[:, 2], R_true[:, 2]), -1.0, 1.0))
    return float(np.degrees(np.arccos(abs(c) if flip_symmetric else c)))


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rigid T (4x4) minimising sum |T src_i - dst_i|^2 (Umeyama without scale)."""
    _, R, t = umeyama(src, dst, with_scale=False)
    return sim3_matrix(1.0, R, t)


def ransac_kabsch(src: np.ndarray, dst: np.ndarray, *, threshold_m: float, iterations: int,
                  rng: np.random.Generator, min_inliers: int = 3):
    """Robust rigid fit of 3D-3D matches: (T, inlier mask) or (None, empty mask).

    Minimal samples of 3 with a non-degenerate triangle; the best consensus is refit on all its
    inliers. Vectorised over hypotheses: a few hundred cost well under a millisecond.
    """
    n = len(src)
    if n < max(3, min_inliers):
        return None, np.zeros(n, bool)
    s = rng.integers(0, n, size=(iterations, 3))
    a, b, c = src[s[:, 0]], src[s[:, 1]], src[s[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    s = s[area > 1e-8]
    if len(s) == 0:
        return None, np.zeros(n, bool)
    P, Q = src[s], dst[s]  # (H, 3, 3)
    cp, cq = P.mean(1, keepdims=True), Q.mean(1, keepdims=True)
    H = np.einsum("hki,hkj->hij", P - cp, Q - cq)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("hji,hkj->hik", Vt, U)))
    d[d == 0] = 1.0
    Vt[:, 2, :] *= d[:, None]
    R = np.einsum("hji,hkj->hik", Vt, U)  # V diag(1,1,d) U^T
    t = cq[:, 0] - np.einsum("hij,hj->hi", R, cp[:, 0])
    pred = np.einsum("hij,nj->hni", R, src) + t[:, None, :]
    inl = np.linalg.norm(pred - dst[None], axis=2) < threshold_m
    best = int(np.argmax(inl.sum(1)))
    mask = inl[best]
    if mask.sum() < max(3, min_inliers):
        return None, mask
    T = kabsch(src[mask], dst[mask])
    mask = np.linalg.norm(transform(T, src) - dst, axis=1) < threshold_m
    if mask.sum() >= 3:
        T = kabsch(src[mask], dst[mask])
    return T, mask


def o3d_cloud(points: np.ndarray, normals: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points)))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(normals))
    return pc


def estimate_normals(points: np.ndarray, radius_m: float, max_nn: int = 20,
                     towards: np.ndarray | None = None) -> np.ndarray:
    """Unit normals by local PCA, flipped to face the point `towards` (e.g. the camera)."""
    pc = o3d_cloud(points)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    n = np.asarray(pc.normals)
    if towards is not None and len(n):
        flip = np.einsum("ij,ij->i", n, towards - points) < 0
        n[flip] *= -1
    return n


def voxel_indices(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Indices of one point per occupied voxel (the first met): a cheap even thinning."""
    if len(points) == 0:
        return np.empty(0, np.int64)
    key = np.floor(points / voxel_m).astype(np.int64)
    key -= key.min(0)
    dims = key.max(0) + 1
    lin = (key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]
    _, first = np.unique(lin, return_index=True)
    return np.sort(first)


def point_to_plane_information(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(6, 6) Gauss-Newton information J^T J of point-to-plane residuals n_i . (p_i - q_i),
    rotation (small-angle vector) first, then translation; normals are the matched surface's.

    Open3D's get_information_matrix_from_point_clouds is point-to-point, blind to the sliding
    directions that make point-to-plane ICP degenerate (along a cylinder's axis, in a plane).
    """
    J = np.hstack([np.cross(points, normals), normals])
    return J.T @ J


def weakest_translation(information: np.ndarray) -> tuple[float, np.ndarray]:
    """(eigenvalue, unit direction) of the least constrained translation, rotation free.

    The Schur complement eliminates the rotation (a pseudo-inverse: a rotation the surface
    leaves free, like a cylinder's spin, constrains nothing), so a slide that a rotation can
    absorb counts as unconstrained too.
    """
    Hrr, Hrt, Htt = information[:3, :3], information[:3, 3:], information[3:, 3:]
    S = Htt - Hrt.T @ np.linalg.pinv(Hrr, rcond=1e-6, hermitian=True) @ Hrt
    w, V = np.linalg.eigh((S + S.T) / 2)
    return float(max(w[0], 0.0)), V[:, 0]
