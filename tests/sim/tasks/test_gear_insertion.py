"""The gear's coarse teeth: fewer shapes, the same bore, tips and mass."""

from __future__ import annotations

import numpy as np
import sapien
from scipy.spatial import Delaunay

from yodo.sim.actors import build_actor, load_part_vertices
from yodo.sim.physics import make_scene
from yodo.sim.tasks.gear_insertion import MIN_TEETH_TO_MERGE, merged_teeth


def _parts(root, gear):
    return [load_part_vertices(root / rel) for rel in gear["collision"]]


def test_merged_teeth_keep_the_bore_and_cover_every_tooth(built_assets):
    root, m = built_assets["gear"]
    for gear in m["instances"]:
        parts = _parts(root, gear)
        merged = merged_teeth(parts, gear["params"])
        if gear["params"]["teeth"] >= MIN_TEETH_TO_MERGE:  # fine teeth: several to a hull
            assert len(merged) < len(parts), gear["name"]
        else:
            assert all(p is q for p, q in zip(parts, merged)), gear["name"]
        radius = lambda p: np.linalg.norm(p[:, :2], axis=1)  # noqa: E731
        # The parts nearest the axis (the bore wedges) pass through untouched.
        bore = min(radius(p).min() for p in parts)
        for p in (p for p in parts if radius(p).min() < bore + 1e-6):
            assert any(np.array_equal(p, q) for q in merged), gear["name"]
        assert max(radius(p).max() for p in merged) == max(radius(p).max() for p in parts)
        # Every part, a hair inside its own hull, lies inside the merged shapes.
        hulls = [Delaunay(p) for p in merged]
        points = np.concatenate([p + 1e-6 * (p.mean(axis=0) - p) for p in parts])
        inside = np.any([h.find_simplex(points) >= 0 for h in hulls], axis=0)
        assert inside.all(), gear["name"]


def test_a_coarse_gear_has_the_exact_gears_mass(built_assets):
    root, m = built_assets["gear"]
    gear = next(g for g in m["instances"] if g["params"]["teeth"] >= MIN_TEETH_TO_MERGE)
    scene = make_scene()
    exact = build_actor(scene, root, gear, name="exact")
    coarse = build_actor(scene, root, gear, name="coarse",
                         collision_parts=lambda parts: merged_teeth(parts, gear["params"]))
    a, b = (e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
            for e in (exact, coarse))
    assert len(b.collision_shapes) < len(a.collision_shapes)
    assert b.mass == a.mass
    np.testing.assert_allclose(b.inertia, a.inertia)
