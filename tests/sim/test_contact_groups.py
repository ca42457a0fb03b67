"""The grasped object meets the fingers and the table through its convex hull, all else through
its exact parts."""

import numpy as np
import pytest
import sapien

from yodo.sim import contact_groups
from yodo.sim.actors import build_actor
from yodo.sim.cell import CellConfig, add_table
from yodo.sim.contact_groups import ROLES, collide
from yodo.sim.physics import make_scene

CELL = (1, 1)  # every shape's default groups


@pytest.mark.parametrize("a, b, touch", [
    ("finger", "hull", True), ("finger", "part", False), ("finger", "support", True),
    ("support", "hull", True), ("support", "part", False), ("part", "part", True),
    ("hull", "hull", False)])
def test_roles(a, b, touch):
    assert collide(ROLES[a], ROLES[b]) is touch
    assert collide(ROLES[b], ROLES[a]) is touch


@pytest.mark.parametrize("role, touch", [("finger", True), ("support", True), ("part", True),
                                         ("hull", False)])
def test_roles_against_the_rest_of_the_cell(role, touch):
    assert collide(ROLES[role], CELL) is touch


def test_unknown_role_is_an_error():
    with pytest.raises(ValueError, match="unknown contact role 'pad'"):
        contact_groups.assign([], "pad")


def _gear(m, name="gear5"):
    return next(i for i in m["instances"] if i["name"] == name)


def test_the_hull_is_one_more_shape_and_leaves_mass_alone(built_assets):
    root, m = built_assets["gear"]
    scene = make_scene()
    exact, hulled = (build_actor(scene, root, _gear(m), name=n, contact_hull=h)
                     for n, h in (("exact", False), ("hulled", True)))
    a, b = (e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent) for e in (exact, hulled))
    assert len(b.collision_shapes) == len(a.collision_shapes) + 1
    assert b.mass == a.mass
    np.testing.assert_allclose(b.inertia, a.inertia)
    groups = [tuple(s.get_collision_groups()[:2]) for s in b.collision_shapes]
    assert groups.count(ROLES["hull"]) == 1
    assert groups.count(ROLES["part"]) == len(groups) - 1


def test_a_gear_rests_on_the_table_on_its_hull_alone(built_assets):
    root, m = built_assets["gear"]
    gear = _gear(m)
    scene = make_scene()
    add_table(scene, CellConfig())
    g = build_actor(scene, root, gear, contact_hull=True,
                    pose=sapien.Pose([0.4, 0.0, 0.002 - gear["bounds_m"][0][2]]))
    for _ in range(500):
        scene.step()
    body = g.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    hull = next(s for s in body.collision_shapes if tuple(s.get_collision_groups()[:2]) == ROLES["hull"])
    touching = [c for c in scene.physx_system.get_contacts() if body in c.bodies]
    assert touching and all(hull in c.shapes for c in touching)
    # Resting on the table plane, as the exact parts would.
    lowest = g.pose.p[2] + gear["bounds_m"][0][2]
    assert abs(lowest) < 2e-4
