"""Closed-form similarity fit (Umeyama 1991), Sim(3) helpers and random rotations. Pure numpy.

``umeyama(src, dst)`` returns the (c, R, t) minimising ``sum_i w_i ||dst_i - (c R src_i + t)||^2``
over scale c > 0, rotation R in SO(3) (never a reflection) and translation t. YODO solves the
7D transform between the scaled NUNOCS prediction ``s * (P_C - 0.5)`` and the observed cloud
with it, in place of catgrasp's RANSAC 9D fit.
"""

from __future__ import annotations

import numpy as np

from yodo.errors import YodoError


class DegenerateFitError(YodoError):
    """Too few points, or points too close to a line/point, for a unique similarity fit."""


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True,
            weights: np.ndarray | None = None, scale_mode: str = "umeyama") -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity ``dst ~ c * R @ src + t``; returns ``(c, R (3x3), t (3,))``.

    ``with_scale=False`` fixes c = 1 (a rigid fit). ``weights`` (N,) >= 0 weight the points.
    ``scale_mode="umeyama"`` is the least-squares scale trace(D S) / var(src); it shrinks when src
    is noisy (errors in the regressor). ``"symmetric"`` is Horn's (1987) scale sqrt(var(dst) /
    var(src)), the same whichever cloud is called src; both agree on exact data.
    Raises ``DegenerateFitError`` for fewer than 3 points, non-finite input, or a source cloud
    with (numerically) zero spread; ``ValueError`` for mismatched shapes.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.ndim != 2 or src.shape[1] != 3 or src.shape != dst.shape:
        raise ValueError(f"umeyama: src and dst must both be (N, 3), got {src.shape} and {dst.shape}")
    n = src.shape[0]
    if n < 3:
        raise DegenerateFitError(f"similarity fit needs at least 3 points, got {n}")
    if not (np.isfinite(src).all() and np.isfinite(dst).all()):
        raise DegenerateFitError("similarity fit got non-finite points")
    if weights is None:
        w = np.full(n, 1.0 / n)
    else:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape[0] != n or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
            raise ValueError("umeyama: weights must be N finite non-negative values with a positive sum")
        w = w / w.sum()
    mu_s = w @ src
    mu_d = w @ dst
    xs = src - mu_s
    xd = dst - mu_d
    var_s = float(w @ np.einsum("ij,ij->i", xs, xs))
    scale_ref = max(float(np.abs(src).max()), 1e-300)
    if not var_s > (1e-12 * scale_ref) ** 2:
        raise DegenerateFitError("similarity fit: the source points have no spread")
    sigma = (xd * w[:, None]).T @ xs  # 3x3 cross-covariance
    u, d, vt = np.linalg.svd(sigma)
    if d[1] <= 1e-12 * max(d[0], 1e-300):
        raise DegenerateFitError("similarity fit: the points are (nearly) collinear")
    sign = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2] = -1.0
    rot = (u * sign) @ vt
    if scale_mode == "umeyama":
        c = float((d * sign).sum() / var_s) if with_scale else 1.0
    elif scale_mode == "symmetric":
        c = float(np.sqrt((w @ np.einsum("ij,ij->i", xd, xd)) / var_s)) if with_scale else 1.0
    else:
        raise ValueError(f"umeyama: scale_mode must be 'umeyama' or 'symmetric', got {scale_mode!r}")
    if with_scale and not c > 0:
        raise DegenerateFitError(f"similarity fit: non-positive scale {c}")
    t = mu_d - c * rot @ mu_s
    return c, rot, t


def sim3_matrix(c: float, rot: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 4x4 matrix of ``x -> c R x + t``."""
    m = np.eye(4)
    m[:3, :3] = c * np.asarray(rot, dtype=np.float64)
    m[:3, 3] = np.asarray(t, dtype=np.float64)
    return m


def apply_sim3(c: float, rot: np.ndarray, t: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``c R p + t`` for each row p of ``pts`` (N, 3)."""
    return c * np.asarray(pts) @ np.asarray(rot).T + np.asarray(t)


def random_rotations(rng: np.random.Generator, n: int, max_deg: float) -> np.ndarray:
    """(n, 3, 3) rotations about uniformly random axes by U(0, max_deg) degrees (Rodrigues)."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True).clip(1e-12)
    ang = np.radians(rng.uniform(0.0, max_deg, size=n))
    k = np.zeros((n, 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    s, c = np.sin(ang)[:, None, None], np.cos(ang)[:, None, None]
    return np.eye(3)[None] + s * k + (1 - c) * (k @ k)
