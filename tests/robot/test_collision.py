"""The arm's collision checker (coal through pinocchio): table, obstacles, attached object."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from yodo.errors import YodoError
from yodo.robot.collision import CollisionChecker, Obstacle
from yodo.robot.kinematics import ArmModel


def _at(x, y, z) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


TABLE = Obstacle.box("table", (1.6, 1.0, 0.05), _at(0.0, 0.0, -0.025))  # top at z = 0
Q_REACH = np.array([0.0, 0.9, 0.0, -1.3, 0.0, 0.9, 0.0])  # TCP 0.14 m above the table, z down
Q_INTO_TABLE = np.array([0.0, 2.0, 0.0, -0.3, 0.0, 0.3, 0.0])  # leans the forearm through it


@pytest.fixture(scope="module")
def arm():
    return ArmModel(world_T_base=_at(-0.55, 0.0, 0.0))


@pytest.fixture(scope="module")
def checker(arm):
    return CollisionChecker(arm, [TABLE], margin_m=0.005)


def test_neutral_pose_is_free_and_a_pose_through_the_table_collides(arm, checker):
    assert not checker.in_collision(arm.neutral)
    assert checker.colliding_pairs(arm.neutral) == []
    assert not checker.in_collision(Q_REACH)
    assert checker.in_collision(Q_INTO_TABLE)
    pairs = checker.colliding_pairs(Q_INTO_TABLE)
    assert pairs and all("table" in pair for pair in pairs)
    assert checker.is_valid(Q_REACH) and not checker.is_valid(Q_INTO_TABLE)


def test_margin_and_obstacle_kinds(arm):
    tcp = arm.fk(Q_REACH)[:3, 3]
    below = _at(*(tcp - (0, 0, 0.04)))  # 4 cm under the fingertips' pad centre
    for obstacle in (Obstacle.box("block", (0.02, 0.02, 0.02), below),
                     Obstacle.cylinder("post", 0.01, 0.02, below),
                     Obstacle.convex("blob", trimesh.creation.icosphere(2, 0.01), below)):
        # The pads reach 1 cm below the TCP and the obstacle's top is 3 cm below: 2 cm apart.
        assert not CollisionChecker(arm, [obstacle], margin_m=0.005).in_collision(Q_REACH)
        near = CollisionChecker(arm, [obstacle], margin_m=0.03)
        assert near.in_collision(Q_REACH), obstacle.kind
        assert near.colliding_pairs(Q_REACH)[0][1] == obstacle.name


def test_self_collision_is_detected(arm, checker):
    # Shoulder and elbow folded back: the forearm comes down onto the base.
    folded = np.array([0.0, -2.02, 0.0, 1.98, -1.27, 1.04, -0.35])
    # The real link meshes intersect there (not just their hulls) ...
    meshes = arm.collision_model.copy()
    names = [g.name for g in meshes.geometryObjects]
    meshes.addCollisionPair(pin.CollisionPair(names.index("lbr_iiwa_link_0_0"),
                                              names.index("lbr_iiwa_link_5_0")))
    assert pin.computeCollisions(arm.model, arm.model.createData(), meshes,
                                 pin.GeometryData(meshes), folded, True)
    # ... and the checker reports it.
    assert checker.in_collision(folded)
    assert ("lbr_iiwa_link_0_0", "lbr_iiwa_link_5_0") in checker.colliding_pairs(folded)


def test_the_wrist_bent_to_its_limit_is_no_self_collision(arm, checker):
    # Links 5 and 7 around wrist joint 6: their hulls meet, the real links never do.
    bent = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 2.09, 0.0])
    assert ("lbr_iiwa_link_5_0", "lbr_iiwa_link_7_0") not in checker.colliding_pairs(bent)


def test_attached_object_collides_with_the_scene_not_the_gripper(arm):
    checker = CollisionChecker(arm, [TABLE])
    rod = trimesh.creation.cylinder(radius=0.01, height=0.1)
    checker.attach(rod, np.eye(4))  # held at the TCP, overlapping the fingers: never a collision
    assert not checker.in_collision(Q_REACH)
    checker.attach(rod, _at(0.0, 0.0, 0.15))  # 10-20 cm out of the gripper: into the table
    assert ("table", "attached_object") in checker.colliding_pairs(Q_REACH)
    checker.detach()
    assert not checker.in_collision(Q_REACH)


def test_collision_bad_input(arm, checker):
    with pytest.raises(YodoError):
        checker.in_collision(np.zeros(6))
    with pytest.raises(YodoError):
        Obstacle.box("bad", (0.1, -0.1, 0.1), np.eye(4))
    with pytest.raises(YodoError):
        CollisionChecker(arm, [TABLE, TABLE])
    with pytest.raises(YodoError):
        CollisionChecker(arm, margin_m=-1.0)


def test_ik_collision_free_avoids_the_table(arm, checker):
    target = arm.fk(Q_REACH)
    r = checker.ik_collision_free(target, seed=1)
    assert r.success and not checker.in_collision(r.q)
    assert np.allclose(arm.fk(r.q)[:3, 3], target[:3, 3], atol=1e-4)
    # A TCP 5 cm under the table top has IK solutions, none of them collision-free.
    under = target.copy()
    under[2, 3] = -0.05
    assert arm.ik(under).success
    assert not checker.ik_collision_free(under).success
