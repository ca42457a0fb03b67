import numpy as np
import trimesh

from yodo.demo.attention import anchors, attention
from yodo.demo.trajectory import ReceptacleDistance


def test_attention_is_highest_nearest_the_receptacle():
    a = attention(np.array([0.01, -0.001, 0.0005]))
    assert a.argmax() == 1 and np.all((a > 0) & (a < 1))


def _load(built_assets, category, instance, receptacle_kind, clearance=None):
    root, manifest = built_assets[category]
    inst = next(e for e in manifest["instances"] if e["name"] == instance)
    recs = [r for r in manifest["receptacles"] if r.get("for_instance") == instance
            and r["kind"] == receptacle_kind]
    if clearance is not None:
        recs = [min(recs, key=lambda r: abs(r["params"]["nominal_clearance_mm"] - clearance))]
    rec = recs[0]
    mesh = trimesh.load(root / inst["mesh"], force="mesh")
    return inst, rec, mesh, trimesh.load(root / rec["mesh"], force="mesh")


def test_a_standing_cell_is_anchored_on_its_negative_end(built_assets):
    inst, rec, mesh, platform = _load(built_assets, "battery", "cell_a", "platform")
    pts = np.asarray(trimesh.sample.sample_surface(mesh, 3000, seed=0)[0])
    T = np.eye(4)
    T[2, 3] = rec["params"]["height_mm"] * 1e-3 + 0.3e-3  # standing, negative end down
    dist = ReceptacleDistance(platform)
    (p,), omega = anchors(T[None], pts, dist, mode="argmax")
    assert p[2] < 1e-4 and omega[0] < 1e-3  # on the flat end face (z = 0 of the cell)
    (c,), _ = anchors(T[None], pts, dist)  # the contact's centroid: the end face's centre
    assert np.linalg.norm(c) < 0.3e-3


def test_a_seated_gear_is_anchored_on_its_bore(built_assets):
    inst, rec, mesh, shaft = _load(built_assets, "gear", "gear_train01", "shaft", clearance=0.5)
    pts = np.asarray(trimesh.sample.sample_surface(mesh, 4000, seed=0)[0])
    T = np.eye(4)
    T[2, 3] = rec["params"]["base_height_mm"] * 1e-3 + 1e-3  # down the shaft, 1 mm above its base
    dist = ReceptacleDistance(shaft)
    (p,), _ = anchors(T[None], pts, dist, mode="argmax")
    assert abs(np.linalg.norm(p[:2]) * 1e3 - inst["params"]["bore_diameter_mm"] / 2) < 0.05
    (c,), _ = anchors(T[None], pts, dist)  # the bore's ring: its centre, on the axis, inside
    lo, hi = np.asarray(inst["bounds_m"])[:, 2]
    assert np.linalg.norm(c[:2]) < 0.3e-3 and lo < c[2] < hi


def test_a_cell_pressing_its_spring_is_anchored_on_its_negative_end(built_assets):
    """In its tray the cell lies along the floor from end to end; what the task is about is its
    negative end in the spring, which the receptacle's distance holds at rest."""
    inst, rec, mesh, tray = _load(built_assets, "battery", "cell_a", "battery_tray")
    pts = np.asarray(trimesh.sample.sample_surface(mesh, 3000, seed=0)[0])
    spring = rec["params"]["spring"]
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # the cell's axis (its z) along the tray's x
    T[:3, 3] = np.asarray(spring["anchor_m"]) + [spring["seated_length_m"], 0, 0]
    length = np.ptp(np.asarray(inst["bounds_m"])[:, 2])
    for dist, near_negative_end in ((ReceptacleDistance.of(rec, tray), True),
                                    (ReceptacleDistance(tray), False)):
        (c,), omega = anchors(T[None], pts, dist)
        assert (c[2] < 0.05 * length) == near_negative_end
    assert omega[0] < 1e-3


def test_without_attention_every_anchor_is_the_category_frames_origin(built_assets):
    inst, rec, mesh, shaft = _load(built_assets, "gear", "gear_train01", "shaft", clearance=0.5)
    pts = np.asarray(trimesh.sample.sample_surface(mesh, 1000, seed=0)[0])
    centre = np.asarray(inst["bounds_m"]).mean(0)
    T = np.repeat(np.eye(4)[None], 3, 0)
    T[:, 2, 3] = [0.05, 0.02, rec["params"]["base_height_mm"] * 1e-3 + 1e-3]
    a, omega = anchors(T, pts, ReceptacleDistance(shaft), mode="origin", origin=centre)
    np.testing.assert_allclose(a, np.repeat(centre[None], 3, 0))
    assert omega[0] > omega[-1]  # the contact's distance is reported still
