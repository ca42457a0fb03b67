"""Rigid motion from synthetic clouds: the feature path (3D matches, RANSAC + Kabsch) and ICP."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from yodo.perception.cloud import (estimate_normals, invert, kabsch, o3d_cloud,
                                   point_to_plane_information, ransac_kabsch, rotation_angle_deg,
                                   transform, weakest_translation)
from yodo.bench.tracker import pose, rot


def _motion():
    return pose((0.012, -0.007, 0.02), rot((0.3, -0.5, 0.8), np.radians(17.0)))


def _surface(rng, n=3000):
    """A bumpy 6 x 5 cm patch: enough curvature for point-to-plane ICP to lock all 6 DoF."""
    xy = rng.uniform(-0.03, 0.03, (n, 2)) * (1.0, 0.8)
    z = 0.004 * np.sin(90 * xy[:, 0]) * np.cos(70 * xy[:, 1]) + 0.01 * xy[:, 0]
    return np.column_stack([xy, z]) + (0.0, 0.0, 0.6)


def test_kabsch_is_exact_on_clean_matches():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20, 3)) * 0.02
    T = _motion()
    assert np.allclose(kabsch(X, transform(T, X)), T, atol=1e-12)


def test_ransac_recovers_motion_despite_outliers():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(80, 3)) * 0.02
    T = _motion()
    Y = transform(T, X) + rng.normal(scale=2e-4, size=X.shape)
    bad = rng.choice(80, 30, replace=False)  # 37 % wrong matches
    Y[bad] += rng.uniform(-0.05, 0.05, (30, 3))
    est, inl = ransac_kabsch(X, Y, threshold_m=0.002, iterations=200, rng=rng)
    assert est is not None
    assert not inl[bad].any() and inl.sum() >= 45
    assert np.linalg.norm(est[:3, 3] - T[:3, 3]) < 3e-4
    assert rotation_angle_deg(est[:3, :3].T @ T[:3, :3]) < 0.1


def test_ransac_gives_up_cleanly():
    rng = np.random.default_rng(2)
    est, inl = ransac_kabsch(np.zeros((2, 3)), np.zeros((2, 3)), threshold_m=0.001,
                             iterations=10, rng=rng)
    assert est is None and not inl.any()


def test_features_then_icp_recover_a_known_motion():
    rng = np.random.default_rng(4)
    src = _surface(rng)
    T = _motion()
    dst = transform(T, src)
    dst = dst + rng.normal(scale=1.5e-4, size=dst.shape)  # sensor-like noise
    # Sparse, noisy "feature" matches on 25 points, 5 of them wrong.
    k = rng.choice(len(src), 25, replace=False)
    Y = dst[k] + rng.normal(scale=8e-4, size=(25, 3))
    Y[:5] += 0.03
    coarse, _ = ransac_kabsch(src[k], Y, threshold_m=0.004, iterations=200, rng=rng)
    assert coarse is not None
    reg = o3d.pipelines.registration
    n = estimate_normals(dst, 0.004, towards=np.zeros(3))
    res = reg.registration_icp(o3d_cloud(src), o3d_cloud(dst, n), 0.004, coarse,
                               reg.TransformationEstimationPointToPlane())
    fine = np.asarray(res.transformation)
    te_c = np.linalg.norm(coarse[:3, 3] - T[:3, 3])
    te_f = np.linalg.norm(fine[:3, 3] - T[:3, 3])
    assert te_f < 2e-4 and te_f <= te_c
    assert rotation_angle_deg(fine[:3, :3].T @ T[:3, :3]) < 0.1
    assert np.allclose(invert(fine) @ fine, np.eye(4), atol=1e-12)


def test_point_to_plane_information_finds_a_cylinders_free_slide():
    """Side points of a cylinder leave the slide along its axis free; an end face pins it."""
    rng = np.random.default_rng(3)
    theta, z = rng.uniform(-1.2, 1.2, 400), rng.uniform(0.0, 0.045, 400)  # the visible side
    axis = np.array([0.6, 0.8, 0.0])
    R = np.column_stack([np.cross(axis, (0, 0, 1)), (0, 0, 1), axis])  # cylinder z -> axis
    side = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    pts, normals = (0.005 * side + np.outer(z, (0, 0, 1))) @ R.T, side @ R.T
    weakness, slide = weakest_translation(point_to_plane_information(pts, normals) / len(pts))
    assert weakness < 1e-6 and abs(slide @ axis) > 0.999
    disc = rng.uniform(-0.004, 0.004, (60, 2))
    cap = np.column_stack([disc, np.full(60, 0.045)]) @ R.T
    both = point_to_plane_information(np.vstack([pts, cap]),
                                      np.vstack([normals, np.tile(axis, (60, 1))]))
    weakness, _ = weakest_translation(both / 460)
    assert weakness > 0.05
