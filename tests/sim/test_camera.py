"""The simulated PhoXi: analytic depth, the noise model, dropout, mirroring SAPIEN, seeds."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import trimesh

from yodo.errors import ConfigError, YodoError
from yodo.sim.camera import CameraConfig, look_at, make_camera, validate
from yodo.sim.sensor_noise import depth_sigma

# A quarter-resolution PhoXi: the same field of view, 16x fewer rays.
SMALL = dict(width=160, height=120, fx=175.0, fy=175.0, cx=79.5, cy=59.5)
# Noise off, and a measuring range wide enough not to gate the analytic scenes.
QUIET = dict(depth_noise_sigma_m=0.0, dropout_rate=0.0, gray_noise_sigma=0.0,
             grazing_dropout_deg=90.0, near_m=0.1, far_m=5.0)


def camera(**kw):
    return make_camera(CameraConfig(**{**SMALL, **QUIET, **kw}))


def quad(half: float = 2.0) -> trimesh.Trimesh:
    v = [[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]
    return trimesh.Trimesh(vertices=v, faces=[[0, 1, 2], [0, 2, 3]], process=False)


def pose(t=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = trimesh.transformations.euler_matrix(*rpy)
    T[:3, 3] = t
    return T


def rays(cfg: CameraConfig) -> np.ndarray:
    """(H, W, 3) camera-frame pixel rays (x, y, 1): z-depth is their hit parameter."""
    u, v = np.meshgrid(np.arange(cfg.width), np.arange(cfg.height))
    return np.stack([(u - cfg.cx) / cfg.fx, (v - cfg.cy) / cfg.fy, np.ones(u.shape)], -1)


def plane_depth(cfg, T) -> np.ndarray:
    """Analytic z-depth of the plane z_local = 0 posed by T in the camera frame (inf: no hit)."""
    n, c = T[:3, 2], T[:3, 3]
    with np.errstate(divide="ignore"):
        z = (n @ c) / (rays(cfg) @ n)
    return np.where(z > 0, z, np.inf)


def sphere_depth(cfg, centre, r) -> np.ndarray:
    d = rays(cfg)
    a = np.einsum("hwk,hwk->hw", d, d)
    b = -2.0 * d @ centre
    disc = b * b - 4.0 * a * (centre @ centre - r * r)
    with np.errstate(invalid="ignore"):
        return np.where(disc >= 0, (-b - np.sqrt(disc)) / (2.0 * a), np.inf)


TILTED = pose((0.05, -0.03, 1.0), (math.radians(30.0), math.radians(-20.0), 0.3))


@pytest.mark.parametrize("static", [True, False], ids=["raycast", "raster"])
def test_plane_depth_is_exact_without_noise(static):
    cam = camera()
    cam.add_actor("plane", quad(), static=static)
    cam.set_pose("plane", TILTED)
    f = cam.render()
    truth = plane_depth(cam.cfg, TILTED)
    assert f.depth.dtype == np.float32 and f.depth.shape == (120, 160)
    hit = f.segmentation > 0
    assert hit.all() and np.isfinite(truth).all()
    assert np.abs(f.depth - truth).max() < 2e-6


@pytest.mark.parametrize("static", [True, False], ids=["raycast", "raster"])
def test_sphere_depth_matches_analytic_within_facet_error(static):
    r, centre = 0.1, np.array([0.03, 0.02, 0.8])
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=r)
    # The mesh is inscribed: its surface lies at most r - (nearest face plane) inside the sphere.
    d_face = np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0]))
    sag = r - d_face.min()
    cam = camera()
    cam.add_actor("ball", mesh, static=static)
    cam.set_pose("ball", pose(centre))
    f = cam.render()
    truth = sphere_depth(cam.cfg, centre, r)
    hit = f.segmentation > 0
    assert np.isfinite(truth[hit]).all()  # every mesh hit is inside the sphere's silhouette
    # Facets lie behind the sphere by at most the sagitta along the normal, so by at most
    # sag / cos(incidence) along the ray: bound it where the incidence is below 60 deg.
    d = rays(cam.cfg)
    normal = (d * truth[..., None] - centre) / r
    with np.errstate(invalid="ignore"):
        cos = np.abs(np.einsum("hwk,hwk->hw", normal, d)) / np.linalg.norm(d, axis=-1)
    face_on = hit & (cos > 0.5)
    assert face_on.sum() > 0.6 * hit.sum()
    err = f.depth[face_on] - truth[face_on]
    assert err.min() > -2e-6 and (err - 1.01 * sag / cos[face_on]).max() < 2e-6
    missing = np.isfinite(truth) & ~hit  # only on the silhouette rim
    assert missing.sum() < 0.05 * np.isfinite(truth).sum()


def test_depth_noise_follows_sigma_model():
    cfg = dict(depth_noise_sigma_m=0.0005, width=320, height=240, fx=350.0, fy=350.0,
               cx=159.5, cy=119.5)
    cam = camera(**cfg)
    cam.add_actor("plane", quad(), static=True)
    cam.set_pose("plane", TILTED)
    truth = plane_depth(cam.cfg, TILTED)
    res = []
    for k in range(2):
        f = cam.render(timestamp_s=0.1 * k)
        res.append((f.depth - truth) / depth_sigma(truth, cam.cfg.depth_noise_sigma_m))
    r = np.concatenate([x.ravel() for x in res])
    n = r.size
    # Standardised residuals are N(0, 1): 5-sigma bounds of the sample mean and std.
    assert abs(r.mean()) < 5 / math.sqrt(n)
    assert abs(r.std() - 1.0) < 5 / math.sqrt(2 * n)
    # sigma grows as z^2: the residual spread scales with it across the tilted plane.
    near, far = truth < np.percentile(truth, 20), truth > np.percentile(truth, 80)
    raw = res[0] * depth_sigma(truth, cam.cfg.depth_noise_sigma_m)
    ratio = raw[far].std() / raw[near].std()
    rms = [np.sqrt(np.mean(depth_sigma(truth[m], 1.0) ** 2)) for m in (far, near)]
    expect = rms[0] / rms[1]
    assert abs(ratio / expect - 1.0) < 0.05
    assert not np.array_equal(res[0], res[1])  # fresh noise every frame


def test_dropout_rate_and_measuring_range():
    p = 0.05
    cam = camera(dropout_rate=p, width=320, height=240, fx=350.0, fy=350.0, cx=159.5,
                 cy=119.5, near_m=0.8, far_m=1.2)
    steep = pose((0.0, 0.0, 1.0), (math.radians(55.0), 0.0, 0.0))  # z spans ~0.7 .. 1.6 m
    cam.add_actor("plane", quad(3.0), static=True)
    cam.set_pose("plane", steep)
    f = cam.render()
    truth = plane_depth(cam.cfg, steep)
    inside = (truth > 0.8 + 1e-4) & (truth < 1.2 - 1e-4)
    outside = (truth < 0.8 - 1e-4) | (truth > 1.2 + 1e-4)
    assert inside.sum() > 10_000 and outside.sum() > 10_000
    assert (f.depth[outside] == 0).all()
    assert (f.gray[outside] > 0).mean() > 0.99  # out of range still has intensity
    dropped = (f.depth[inside] == 0).mean()
    n = inside.sum()
    assert abs(dropped - p) < 5 * math.sqrt(p * (1 - p) / n)
    kept = inside & (f.depth > 0)
    assert np.abs(f.depth[kept] - truth[kept]).max() < 2e-6


def test_grazing_surfaces_lose_depth():
    cam = camera(grazing_dropout_deg=80.0)
    cam.add_actor("steep", quad(0.3), static=True)
    cam.add_actor("mild", quad(0.3), static=True)
    cam.set_pose("steep", pose((-0.15, 0.0, 1.0), (0.0, math.radians(87.0), 0.0)))
    cam.set_pose("mild", pose((0.2, 0.0, 1.0), (0.0, math.radians(60.0), 0.0)))
    f = cam.render()
    steep, mild = f.segmentation == 1, f.segmentation == 2
    assert steep.sum() > 20 and mild.sum() > 500
    # Near the optical axis the view angle ~ the tilt: 87 deg is past 80, 60 is not.
    assert (f.depth[steep] == 0).mean() > 0.9
    assert (f.depth[mild] > 0).all()


def test_segmentation_ids_and_occlusion():
    cam = camera()
    table = cam.add_actor("table", quad(), static=True)
    box = cam.add_actor("box", trimesh.creation.box(extents=(0.2, 0.2, 0.2)), actor_id=7)
    gear = cam.add_actor("gear", trimesh.creation.annulus(0.01, 0.05, 0.02, sections=64))
    assert (table, box, gear) == (1, 7, 8)
    cam.set_pose("table", pose((0.0, 0.0, 1.5)))
    cam.set_pose("box", pose((0.0, 0.0, 1.0)))
    cam.set_pose("gear", pose((0.0, 0.0, 0.6), (0.3, 0.0, 0.0)))  # in front of the box
    f = cam.render()
    seg = f.segmentation
    assert seg.dtype == np.int32
    assert seg[59, 79] == 8 or seg[59, 79] == 7  # centre: gear ring or through its bore
    assert set(np.unique(seg)) == {1, 7, 8}
    assert seg[0, 0] == 1
    # Depth is that of the id shown.
    assert abs(f.depth[seg == 7].max() - 0.9) < 1e-5
    assert f.depth[seg == 8].max() < 0.7
    cam.set_pose("table", pose((0.0, 0.0, 1.5)) @ pose((5.0, 0.0, 0.0)))  # away
    assert (cam.render().segmentation[0] == 0).all()


def test_rasteriser_matches_ray_caster_on_robot_link():
    import pybullet_data

    link = trimesh.load(os.path.join(pybullet_data.getDataPath(), "kuka_iiwa/meshes/link_6.obj"),
                        force="mesh")
    gear = trimesh.creation.annulus(0.004, 0.025, 0.008, sections=256)
    world_T_cam = look_at((0.5, -0.4, 0.5), (0.0, 0.0, 0.05))
    frames = []
    for static in (True, False):
        cam = camera(width=320, height=240, fx=350.0, fy=350.0, cx=159.5, cy=119.5)
        cam.set_camera_pose(world_T_cam)
        cam.add_actor("link", link, static=static)
        cam.add_actor("gear", gear, static=static)
        cam.set_pose("link", pose((0.0, 0.0, 0.1), (0.4, -0.2, 1.0)))
        cam.set_pose("gear", pose((0.05, -0.05, 0.2), (1.0, 0.3, 0.0)))
        frames.append(cam.render())
    cast, raster = frames
    assert cast.meta["rays_cast"] > 0 and raster.meta["rays_cast"] == 0
    assert raster.meta["fragments"] > 0
    assert (cast.segmentation > 0).sum() > 2000
    # Same pixel coverage up to float rounding exactly on an edge, same depth.
    same = cast.segmentation == raster.segmentation
    assert (~same).sum() <= 3
    assert np.abs(cast.depth - raster.depth)[same].max() < 2e-5


def test_raster_has_no_cracks_between_thin_triangles():
    # A disc of 720 slivers meeting at the centre: any crack along a shared edge shows up.
    k, r = 720, 0.1
    ang = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    v = np.vstack([[0.0, 0.0, 0.0], np.stack([r * np.cos(ang), r * np.sin(ang), 0 * ang], 1)])
    faces = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)]
    cam = camera()
    cam.add_actor("disc", trimesh.Trimesh(v, faces, process=False))
    cam.set_pose("disc", pose((0.0, 0.0, 0.5), (0.0, 0.0, 0.1)))
    f = cam.render()
    assert f.meta["fragments"] > 0 and f.meta["rays_cast"] == 0
    u, v = np.meshgrid(np.arange(160) - 79.5, np.arange(120) - 59.5)
    rho = np.hypot(u, v) / 175.0 * 0.5  # radius on the disc plane, metres
    assert (f.segmentation[rho < r - 0.004] == 1).all()  # 0.004 m ~ 1.4 px
    assert (f.segmentation[rho > r + 0.004] == 0).all()


def test_actor_straddling_the_camera_plane_falls_back_to_casting():
    cam = camera()
    cam.add_actor("floor", quad(3.0))  # dynamic, and it extends behind the camera
    T = pose((0.0, 0.3, 0.0), (math.radians(90.0), 0.0, 0.0))  # the plane y = 0.3, below
    cam.set_pose("floor", T)
    f = cam.render()
    assert f.meta["rays_cast"] > 0
    truth = plane_depth(cam.cfg, T)
    x = truth * rays(cam.cfg)[..., 0]
    inside = (truth <= 3.0) & (np.abs(x) <= 3.0)  # the quad spans |x|, |z| <= 3 m
    hit = f.segmentation > 0
    assert abs(int(hit.sum()) - int(inside.sum())) <= 2 * cam.cfg.width  # up to the far edge
    ok = hit & inside & (f.depth > 0)
    assert ok.sum() > 5000
    assert np.abs(f.depth[ok] - truth[ok]).max() < 2e-6


def test_texture_moves_with_the_object():
    # Flat lighting, so the gray level is the albedo texture alone.
    cam = camera(ambient=1.0, diffuse=0.0)
    cam.add_actor("plane", quad(), albedo=0.5)
    k = 7  # pixels: at z = 1 m a shift of k / fx metres moves the image k columns
    cam.set_pose("plane", pose((0.0, 0.0, 1.0)))
    a = cam.render().gray.astype(int)
    cam.set_pose("plane", pose((k / cam.cfg.fx, 0.0, 1.0)))
    b = cam.render().gray.astype(int)
    assert a.std() > 10  # there is texture for a tracker to hold on to
    assert np.abs(b[:, k:] - a[:, :-k]).max() <= 1
    assert np.abs(b - a).mean() > 5


def _scene(cam):
    cam.add_actor("table", quad(), static=True)
    cam.add_actor("box", trimesh.creation.box(extents=(0.1, 0.1, 0.1)))
    cam.set_camera_pose(look_at((0.6, -0.3, 0.7), (0.0, 0.0, 0.0)))
    for k in range(3):
        cam.set_pose("box", pose((0.02 * k, 0.0, 0.05), (0.0, 0.0, 0.2 * k)))
        yield cam.render(timestamp_s=0.1 * k)


def test_frames_are_deterministic_for_a_seed():
    noisy = dict(depth_noise_sigma_m=0.0002, dropout_rate=0.01, gray_noise_sigma=2.0,
                 grazing_dropout_deg=80.0)
    a = list(_scene(camera(seed=3, **noisy)))
    b = list(_scene(camera(seed=3, **noisy)))
    c = list(_scene(camera(seed=4, **noisy)))
    for fa, fb, fc in zip(a, b, c):
        assert np.array_equal(fa.gray, fb.gray) and np.array_equal(fa.depth, fb.depth)
        assert np.array_equal(fa.segmentation, fb.segmentation)
        assert not np.array_equal(fa.depth, fc.depth) and not np.array_equal(fa.gray, fc.gray)
        assert np.array_equal(fa.segmentation, fc.segmentation)  # noise never moves labels
    assert [f.timestamp_s for f in a] == [0.0, 0.1, 0.2]


def test_camera_mirrors_sapien_actor_poses():
    sapien = pytest.importorskip("sapien")
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    b = scene.create_actor_builder()
    b.add_box_collision(half_size=[0.05, 0.05, 0.05])
    box = b.build_kinematic(name="box")
    cam = camera()
    box_id = cam.add_actor("box", trimesh.creation.box(extents=(0.1, 0.1, 0.1)))
    centroid = []
    for x in (0.0, 0.15):
        box.set_pose(sapien.Pose(p=[x, 0.0, 1.0]))
        cam.mirror_sapien({"box": box})
        f = cam.render()
        mask = f.segmentation == box_id
        assert mask.sum() > 100
        assert abs(np.median(f.depth[mask]) - 0.95) < 1e-5  # the face nearest the camera
        centroid.append(np.argwhere(mask).mean(0))
    # x = 0.15 m at z = 0.95 m moves the image fx * 0.15 / 0.95 columns right.
    du = centroid[1][1] - centroid[0][1]
    assert abs(du - cam.cfg.fx * 0.15 / 0.95) < 2.0
    assert abs(centroid[1][0] - centroid[0][0]) < 0.5


def test_due_follows_the_camera_rate():
    cam = camera(rate_hz=10.0)
    assert cam.due(0.0)
    cam.render(timestamp_s=0.0)
    t, renders = 0.0, [0.0]
    for _ in range(500):  # 1 s of 2 ms physics steps, with the float drift that brings
        t += 0.002
        if cam.due(t):
            cam.render(timestamp_s=t)
            renders.append(t)
    assert len(renders) == 11
    assert np.allclose(np.diff(renders), 0.1, atol=1e-9)


@pytest.mark.parametrize("key,value", [
    ("width", 0), ("fx", -1.0), ("near_m", 0.0), ("far_m", 0.2), ("rate_hz", 0.0),
    ("dropout_rate", 1.5),
    ("grazing_dropout_deg", 0.0), ("backend", "vulkan"), ("depth_noise_sigma_m", -1e-3),
])
def test_validate_names_the_bad_key(key, value):
    with pytest.raises(ConfigError) as e:
        validate(CameraConfig(**{key: value}), prefix="camera")
    assert e.value.key == f"camera.{key}"


def test_poses_are_checked():
    cam = camera()
    cam.add_actor("a", quad())
    with pytest.raises(KeyError):
        cam.set_pose("b", np.eye(4))
    with pytest.raises(ValueError):
        cam.set_pose("a", np.eye(4) * 2.0)
    with pytest.raises(ValueError):
        cam.add_actor("a", quad())


def test_sapien_backend_without_vulkan_skips_cleanly():
    try:
        cam = make_camera(CameraConfig(**SMALL, backend="sapien"))
    except YodoError as e:
        assert str(e).startswith("camera=sapien needs a Vulkan rendering device: ")
        pytest.skip(str(e))
    cam.add_actor("plane", quad(), static=True)
    cam.set_pose("plane", TILTED)
    f = cam.render()
    hit = f.depth > 0
    assert hit.mean() > 0.9
    truth = plane_depth(cam.cfg, TILTED)
    assert np.median(np.abs(f.depth[hit] - truth[hit])) < 5 * depth_sigma(1.2, 0.0002) + 1e-4


def test_bench_returns_its_keys():
    from yodo.bench.camera import run

    out = run(["frames=3", "width=320", "height=240", "fx=350", "fy=350", "cx=159.5",
               "cy=119.5"])
    for key in ("width", "height", "ms_per_frame", "ms_per_frame_p95", "frames", "triangles",
                "backend"):
        assert key in out
    assert out["frames"] == 3 and out["width"] == 320 and out["backend"] == "raycast"
    assert out["triangles"] > 15_000 and out["ms_per_frame"] > 0
    assert out["moving_pixel_fraction"] > 0.01  # the arm is in view
    with pytest.raises(ConfigError):
        run(["bogus=1"])
