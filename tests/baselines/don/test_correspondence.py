import numpy as np
import open3d as o3d
import trimesh

from yodo.baselines.crop import crop_box, take
from yodo.baselines.don import correspondence as corr
from yodo.observation import Intrinsics

K = Intrinsics(700.0, 700.0, 159.5, 119.5, 320, 240)


def _look_at(eye, target=(0.0, 0.0, 0.0)):
    """world_T_camera, OpenCV frame (z forward, y down), world z up."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.c_[x, np.cross(z, x), z]
    T[:3, 3] = eye
    return T


def _render(mesh, T):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], -1)
    rays = np.concatenate([np.broadcast_to(T[:3, 3], d.shape), d @ T[:3, :3].T], -1)
    t = scene.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6).astype(np.float32)))["t_hit"].numpy()
    depth = np.where(np.isfinite(t), t, 0.0).reshape(K.height, K.width).astype(np.float32)
    return depth  # t along a ray with z = 1 is the z-depth


def test_reprojected_matches_between_two_views_land_on_the_same_surface_point():
    mesh = trimesh.creation.capsule(height=0.03, radius=0.012, count=[32, 32])
    views = [_look_at((0.3, 0.05, 0.2)), _look_at((0.05, 0.3, 0.25))]
    crops = []
    for T in views:
        depth = _render(mesh, T)
        mask = depth > 0
        c = take(np.zeros(depth.shape, np.uint8), depth, mask, crop_box(mask, 0.25, 24.0), 64)
        world = corr.to_world(T, corr.crop_points_camera(c.depth, c.box, K))
        crops.append((c, world))
    (a, wa), (b, wb) = crops
    valid_a, valid_b = (c.mask.ravel() & (c.depth.ravel() > 0) for c in (a, b))
    # Loosely gated, most matches already sit on one point: the reprojection itself is right.
    ia, ib = corr.reprojection_matches(wa, valid_a, wb, valid_b, b.box, views[1], K, 300,
                                       np.random.default_rng(0), 0.005)
    assert len(ia) > 100
    assert np.median(np.linalg.norm(wa[ia] - wb[ib], axis=1)) < 0.8e-3  # a crop pixel: ~1.1 mm
    # At training's gate, every one lies within 1 mm, and most of them survive it.
    ja, jb = corr.reprojection_matches(wa, valid_a, wb, valid_b, b.box, views[1], K, 300,
                                       np.random.default_rng(0), 0.001)
    gap = np.linalg.norm(wa[ja] - wb[jb], axis=1)
    assert len(ja) > 0.8 * len(ia) and gap.max() < 1e-3


def test_canonical_coordinates_match_scaled_instances_and_a_turned_over_plain_gear():
    bounds = np.array([[-0.02, -0.02, 0.0], [0.02, 0.02, 0.01]])
    p = np.array([[0.01, 0.0, 0.002], [0.0, -0.015, 0.009]])
    T = np.eye(4)
    T[:3, 3] = (0.5, 0.1, 0.0)
    c = corr.canonical(corr.to_world(T, p), T, bounds, False)
    # Twice the size: the same place on it has the same coordinates.
    T2 = T.copy()
    c2 = corr.canonical(corr.to_world(T2, 2 * p), T2, 2 * bounds, False)
    assert np.allclose(c, c2)
    # A flip-symmetric gear lying upside down: its upper face is still z = 1.
    flip = T @ np.diag([1.0, -1.0, -1.0, 1.0])
    top = corr.to_world(flip, np.array([[0.0, 0.0, 0.0]]))  # its own z = 0 face, now on top
    assert np.isclose(corr.canonical(top, flip, bounds, True)[0, 2], 1.0)
    assert np.isclose(corr.canonical(top, flip, bounds, False)[0, 2], 0.0)
    # Azimuth from the camera's side: the same point seen from where it turned stays put.
    cam = np.array([1.0, 0.1, 0.3])
    Rz = np.eye(4)
    Rz[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [0, 0, 1])[:3, :3]
    T3 = T @ Rz
    q = corr.to_world(T3, p)
    cam3 = corr.to_world(T @ Rz @ np.linalg.inv(T), cam[None])[0]
    assert np.allclose(corr.canonical(corr.to_world(T, p), T, bounds, False, cam),
                       corr.canonical(q, T3, bounds, False, cam3))


def test_non_matches_are_farther_than_the_threshold():
    rng = np.random.default_rng(0)
    ca, cb = rng.uniform(0, 1, (100, 3)), rng.uniform(0, 1, (100, 3))
    na, nb = corr.nonmatches(ca, np.arange(20), cb, np.ones(100, bool), 10, rng, 0.3)
    assert len(na) > 0 and (np.linalg.norm(ca[na] - cb[nb], axis=1) > 0.3).all()


def test_a_solid_of_revolution_has_coordinates_that_no_turn_about_its_axis_changes():
    bounds = np.array([[-0.01, -0.01, 0.0], [0.01, 0.01, 0.05]])
    T = np.eye(4)
    p = np.array([[0.01, 0.0, 0.01], [0.0, -0.01, 0.01], [0.0, 0.0, 0.05]])
    c = corr.canonical(corr.to_world(T, p), T, bounds, False, symmetric=True)
    assert np.allclose(c[0], c[1]) and np.allclose(c[0], [1.0, 0.0, 0.2])
    assert np.allclose(c[2], [0.0, 0.0, 1.0])  # the far end's centre: no longer like the near one
