import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.conftest import compose_assets
from yodo.assets.build import bore_radius_from_parts, build, shaft_radius_from_parts
from yodo.assets.gear import GearParams, tip_radius_mm

REQUIRED = {"name", "split", "params", "mesh", "collision", "extents_m", "symmetry"}


def _load_parts(root: Path, entry: dict) -> list[np.ndarray]:
    return [np.asarray(trimesh.load(root / f, force="mesh", process=False).vertices) for f in entry["collision"]]


@pytest.mark.parametrize("category,n_test", [("gear", 7), ("battery", 9)])
def test_splits_counts_and_fields(built_assets, category, n_test):
    _, m = built_assets[category]
    train = [i["name"] for i in m["instances"] if i["split"] == "train"]
    test = [i["name"] for i in m["instances"] if i["split"] == "test"]
    assert len(test) == n_test
    assert len(train) >= 10
    assert not set(train) & set(test)
    for inst in m["instances"]:
        assert REQUIRED <= inst.keys()
        assert inst["symmetry"]["axis"] == [0.0, 0.0, 1.0] and inst["symmetry"]["step_deg"] == 5.0
        assert inst["symmetry"]["order"] == 72
    for r in m["receptacles"]:
        assert {"kind", "for_instance", "params", "mesh", "collision"} <= r.keys()


@pytest.mark.parametrize("category", ["gear", "battery"])
def test_meshes_watertight_and_parts_tile_the_solid(built_assets, category):
    root, m = built_assets[category]
    for entry in m["instances"] + m["receptacles"]:
        mesh = trimesh.load(root / entry["mesh"], force="mesh")
        assert mesh.is_watertight, entry["name"]
        parts = [trimesh.load(root / f, force="mesh") for f in entry["collision"]]
        assert all(p.is_watertight and p.is_convex for p in parts), entry["name"]
        # Same solid: the parts' volumes add up to the mesh's (up to float rounding in the boolean
        # kernel and the files; a missing or extra tooth sliver would be ~1e-3).
        assert sum(p.volume for p in parts) == pytest.approx(mesh.volume, rel=5e-6), entry["name"]
        assert np.allclose(mesh.extents, entry["extents_m"])


def test_every_shaft_clearance_is_exact(built_assets):
    root, m = built_assets["gear"]
    by_name = {i["name"]: i for i in m["instances"]}
    shafts = [r for r in m["receptacles"] if r["kind"] == "shaft"]
    assert len(shafts) == 3 * len(by_name)
    for r in shafts:
        gear = by_name[r["for_instance"]]
        base_top = r["params"]["base_height_mm"] * 1e-3
        gap = bore_radius_from_parts(_load_parts(root, gear)) - shaft_radius_from_parts(_load_parts(root, r), base_top)
        expected_m = (gear["params"]["bore_diameter_mm"] - r["params"]["shaft_diameter_mm"]) * 1e-3
        assert abs(2 * gap - expected_m) < 1e-6, r["name"]
        assert abs(r["clearance_mm"] * 1e-3 - expected_m) < 1e-6, r["name"]
        nominal = r["params"]["nominal_clearance_mm"]
        bore = gear["params"]["bore_diameter_mm"]
        want = nominal if bore - nominal >= 3.0 else 3.0  # the paper's 3 mm for small bores
        assert r["clearance_mm"] == pytest.approx(want, abs=1e-3), r["name"]
    assert {round(r["clearance_mm"], 3) for r in shafts} >= {0.1, 0.5, 5.0, 3.0}


def test_gears_fit_the_gripper_and_have_real_teeth(built_assets):
    _, m = built_assets["gear"]
    for inst in m["instances"]:
        p = GearParams(**inst["params"])
        assert 2 * tip_radius_mm(p) <= 46.0
        assert max(inst["extents_m"][:2]) <= 0.046 + 1e-9


def test_battery_receptacles_match_their_cells(built_assets):
    _, m = built_assets["battery"]
    cells = {i["name"]: i for i in m["instances"]}
    trays = [r for r in m["receptacles"] if r["kind"] == "battery_tray"]
    platforms = [r for r in m["receptacles"] if r["kind"] == "platform"]
    assert len(trays) == len(platforms) == len(cells)
    for r in trays:
        cell = cells[r["for_instance"]]["params"]
        spring = r["params"]["spring"]
        assert spring["free_length_m"] == pytest.approx(0.016)
        room_m = (r["params"]["inner_length_mm"] - cell["length_mm"]) * 1e-3
        assert 0 < room_m <= spring["free_length_m"] / 2  # must compress the spring to half or less
        assert r["params"]["inner_width_mm"] > cell["diameter_mm"]
        # Below the equator, so a gripper holding the cell there clears them; high enough to box it.
        assert 0.3 * cell["diameter_mm"] <= r["params"]["wall_height_mm"] < 0.5 * cell["diameter_mm"]


def _tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file() and ".hydra_run" not in p.parts):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def test_seeded_generation_is_deterministic(tmp_path):
    def gen(seed, sub):
        out = tmp_path / sub
        cfg = compose_assets("category=gear", f"out_dir={out}", "category.generator.count=3",
                             f"category.generator.seed={seed}", "category.test=[]",
                             "category.train=[]")
        build(cfg)
        return out

    a, b, c = gen(7, "a"), gen(7, "b"), gen(8, "c")
    assert _tree_digest(a) == _tree_digest(b)
    ma, mc = (json.loads((d / "manifest.json").read_text()) for d in (a, c))
    assert [i["params"] for i in ma["instances"]] != [i["params"] for i in mc["instances"]]
    assert len(ma["instances"]) == 3 and all(i["split"] == "train" for i in ma["instances"])


def test_failed_build_leaves_the_previous_build_whole(tmp_path, monkeypatch):
    from yodo.assets import build as build_mod

    out = tmp_path / "battery"
    cfg = compose_assets("category=battery", f"out_dir={out}")
    build(cfg)
    before = _tree_digest(out)

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(build_mod, "_write_obj", boom)
    with pytest.raises(RuntimeError):
        build(cfg)
    assert _tree_digest(out) == before  # no half-written mesh in it
    assert [p.name for p in tmp_path.iterdir()] == ["battery"]  # and no stage beside it


FIVE_DEG = np.radians(5.0) * np.arange(72)


def test_flip_detector_reads_the_geometry():
    from yodo.assets import battery, gear
    from yodo.geometry.polygon import regular_polygon
    from yodo.geometry.solid import Slab, flip_symmetric

    disk = lambda r: regular_polygon(r, 32)  # noqa: E731
    # a stack mirrored about its mid-plane (a bobbin)
    bobbin = [Slab(0.0, 0.002, disk(0.01)), Slab(0.002, 0.008, disk(0.004)), Slab(0.008, 0.010, disk(0.01))]
    assert flip_symmetric(bobbin, FIVE_DEG)
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1.0]]) * 0.01
    turned = square @ np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]).T
    # two squares, the upper one turned by 0.3 rad: a half turn maps the pair onto itself only
    # when composed with the rotation by 0.3 rad
    assert not flip_symmetric([Slab(0, 0.01, square), Slab(0.01, 0.02, turned)], [0.0, -0.3])
    assert flip_symmetric([Slab(0, 0.01, square), Slab(0.01, 0.02, turned)], [0.0, 0.3])
    # a cell: the terminal nub at one end only; without it the cell is symmetric
    assert not flip_symmetric(battery.slabs(battery.BatteryParams()), FIVE_DEG)
    assert not flip_symmetric(battery.slabs(battery.BatteryParams(nub_height_mm=0.4, nub_diameter_mm=3.0)), FIVE_DEG)
    assert flip_symmetric(battery.slabs(battery.BatteryParams(nub_height_mm=0.0, wrap_step_mm=0.2,
                                                              wrap_step_length_mm=1.5)), FIVE_DEG)
    # a gear: its simplified tooth profile mirrors within tolerance; a hub on one face breaks it
    plain = gear.GearParams(module_mm=2.0, teeth=18, face_width_mm=15.0, bore_diameter_mm=12.0)
    assert flip_symmetric(gear.slabs(plain), FIVE_DEG)
    hub = gear.GearParams(module_mm=1.0, teeth=20, face_width_mm=10.0, bore_diameter_mm=6.0,
                          hub_diameter_mm=12.0, hub_length_mm=10.0)
    assert not flip_symmetric(gear.slabs(hub), FIVE_DEG)


def test_manifest_records_the_flip_per_instance(built_assets):
    from yodo.assets.symmetry import load_flips, rotation_group

    for category in ("gear", "battery"):
        root, m = built_assets[category]
        for inst in m["instances"]:
            params = inst["params"]
            plain_gear = category == "gear" and params["hub_length_mm"] == 0
            assert inst["symmetry"]["flip"] is plain_gear, inst["name"]
        assert rotation_group(m) == {"type": "rotation_z", "axis": [0.0, 0.0, 1.0], "step_deg": 5.0, "order": 72}
        names = [i["name"] for i in m["instances"]]
        assert list(load_flips(root, names[::-1])) == [i["symmetry"]["flip"] for i in m["instances"]][::-1]


def test_flip_readers_name_what_to_rerun(tmp_path, built_assets):
    from yodo.assets.symmetry import load_flips
    from yodo.errors import ArtifactError

    root, m = built_assets["battery"]
    with pytest.raises(ArtifactError, match="'nonesuch'.*rule 'datagen'"):
        load_flips(root, ["nonesuch"])
    old = dict(m, instances=[dict(i, symmetry={k: v for k, v in i["symmetry"].items() if k != "flip"})
                             for i in m["instances"]])
    (tmp_path / "manifest.json").write_text(json.dumps(old))
    with pytest.raises(ArtifactError, match="symmetry.flip.*rule 'assets'"):
        load_flips(tmp_path, [m["instances"][0]["name"]])
    with pytest.raises(ArtifactError, match="rule 'assets'"):
        load_flips(tmp_path / "missing", ["x"])


def test_a_tray_task_frame_is_at_its_spring_whatever_its_length(built_assets):
    """A pose a fixed way from one tray's spring is the same way from another's after the carry
    between their task frames, though the trays are of other lengths and centred."""
    from yodo.assets.receptacles import task_frame

    _, manifest = built_assets["battery"]
    a, b = [r for r in manifest["receptacles"] if r["kind"] == "battery_tray"][:2]
    assert a["params"]["inner_length_mm"] != b["params"]["inner_length_mm"]
    Fa, Fb = task_frame(a["kind"], a["params"]), task_frame(b["kind"], b["params"])
    np.testing.assert_allclose(Fa[:3, 3], a["params"]["spring"]["anchor_m"])
    pose_a = Fa.copy()
    pose_a[:3, 3] += [0.0075, 0.0, 0.0]  # the spring's seated length out from its mount
    pose_b = Fb @ np.linalg.inv(Fa) @ pose_a
    np.testing.assert_allclose(pose_b[:3, 3] - b["params"]["spring"]["anchor_m"], [0.0075, 0, 0],
                               atol=1e-12)
    shaft = next(r for r in manifest["receptacles"] if r["kind"] != "battery_tray")
    np.testing.assert_array_equal(task_frame(shaft["kind"], shaft["params"]), np.eye(4))
