"""The exact convex parts survive PhysX cooking, and a 0.1 mm clearance is real in physics."""

import numpy as np
import pytest
import sapien
import shapely

from yodo.sim.actors import build_actor
from yodo.sim.physics import make_scene


def _shaft_for(manifest, gear_name, clearance_mm):
    return next(r for r in manifest["receptacles"]
                if r["for_instance"] == gear_name and r["params"]["nominal_clearance_mm"] == clearance_mm)


def _cooked_xy(entity):
    comp = entity.find_component_by_type(sapien.physx.PhysxRigidBaseComponent)
    for shape in comp.collision_shapes:
        v = np.asarray(shape.get_vertices(), dtype=np.float64) * np.asarray(shape.get_scale())
        yield v


def test_cooked_shapes_keep_the_clearance_exact(built_assets):
    root, m = built_assets["gear"]
    scene = make_scene()
    for gear in m["instances"]:
        g = build_actor(scene, root, gear, body_type="static", name=gear["name"])
        bore = min(shapely.MultiPoint(v[:, :2]).convex_hull.distance(shapely.Point(0, 0)) for v in _cooked_xy(g))
        for shaft in (r for r in m["receptacles"] if r["for_instance"] == gear["name"]):
            s = build_actor(scene, root, shaft, body_type="static")
            base_top = shaft["params"]["base_height_mm"] * 1e-3
            r_shaft = max(np.linalg.norm(v[:, :2], axis=1).max() for v in _cooked_xy(s) if v[:, 2].min() >= base_top - 1e-6)
            # float32 vertices in millimetres: ~1e-9 m
            assert abs(2 * (bore - r_shaft) - shaft["clearance_mm"] * 1e-3) < 1e-6, shaft["name"]


def _lower_gear(root, m, gear_name, offset_m, steps=400, contact_hull=False):
    gear = next(i for i in m["instances"] if i["name"] == gear_name)
    shaft = _shaft_for(m, gear_name, 0.1)
    top = shaft["bounds_m"][1][2]
    scene = make_scene()
    build_actor(scene, root, shaft, body_type="static")
    g = build_actor(scene, root, gear, pose=sapien.Pose([offset_m, 0.0, top + 0.002]),
                    contact_hull=contact_hull)
    body = g.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    # Held upright by the hand: only vertical motion is free.
    body.set_locked_motion_axes([True, True, False, True, True, True])
    for _ in range(steps):
        scene.step()
    return g.pose.p[2], top


# plain; hub + lightening holes; a grasped gear's contact hull must not touch the shaft
@pytest.mark.parametrize("gear_name, contact_hull", [("gear1", False), ("gear5", False),
                                                      ("gear5", True)])
def test_gear_slides_onto_its_0p1mm_shaft_when_aligned(built_assets, gear_name, contact_hull):
    root, m = built_assets["gear"]
    z, top = _lower_gear(root, m, gear_name, 0.00003, contact_hull=contact_hull)
    assert z < top - 0.005, f"gear stopped at {z:.5f} m, shaft top {top:.5f} m"


def test_gear_is_blocked_with_1mm_lateral_offset(built_assets):
    root, m = built_assets["gear"]
    z, top = _lower_gear(root, m, "gear1", 0.001, steps=200)
    assert z == pytest.approx(top, abs=2e-4)


def test_missing_collision_part_is_a_clear_error(built_assets, tmp_path):
    from yodo.errors import ArtifactError

    root, m = built_assets["battery"]
    entry = dict(m["instances"][0], collision=["nope/000.obj"])
    with pytest.raises(ArtifactError, match="nope/000.obj.*rule 'assets'"):
        build_actor(make_scene(), root, entry)
