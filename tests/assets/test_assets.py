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


def test_failed_build_leaves_no_manifest(tmp_path, monkeypatch):
    from yodo.assets import build as build_mod

    cfg = compose_assets("category=battery", f"out_dir={tmp_path}")
    build(cfg)
    assert (tmp_path / "manifest.json").exists()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(build_mod, "_write_obj", boom)
    with pytest.raises(RuntimeError):
        build(cfg)
    assert not (tmp_path / "manifest.json").exists()
