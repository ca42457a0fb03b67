"""The robot's kinematics (pinocchio): FK against pybullet's, meshes, the cell arm's J and IK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from yodo.errors import YodoError
from yodo.robot.cell_urdf import FLANGE_OFFSET_M, GripperSpec, cell_robot_urdf
from yodo.robot.kinematics import ArmModel, IKConfig, RobotModel, kuka_iiwa_urdf


@pytest.fixture(scope="module")
def robot():
    base = np.eye(4)
    base[:3, 3] = (-0.55, 0.05, 0.01)
    return RobotModel(world_T_base=base)


def test_fk_matches_pybullet(robot):
    import pybullet as p

    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(kuka_iiwa_urdf(), basePosition=robot.world_T_base[:3, 3].tolist(),
                          useFixedBase=True, physicsClientId=client)
        rng = np.random.default_rng(3)
        lo, hi = robot.joint_limits
        for _ in range(5):
            q = rng.uniform(lo, hi)
            for j in range(7):
                p.resetJointState(body, j, q[j], physicsClientId=client)
            poses = robot.frame_poses(q)
            for j in range(7):
                link = p.getJointInfo(body, j, physicsClientId=client)[12].decode()
                s = p.getLinkState(body, j, computeForwardKinematics=True,
                                   physicsClientId=client)
                R = np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
                assert np.allclose(poses[link][:3, 3], s[4], atol=1e-6), link
                assert np.allclose(poses[link][:3, :3], R, atol=1e-6), link
                assert np.allclose(robot.link_pose(q, link), poses[link])
    finally:
        p.disconnect(client)


def test_meshes_follow_their_links(robot):
    assert robot.nq == 7 and len(robot.links) == 8
    q = np.zeros(7)
    q[1] = 0.7
    meshes = robot.posed_meshes(q)
    poses = robot.frame_poses(q)
    for lm, m, T in zip(robot.links, meshes, robot.mesh_poses(q)):
        assert len(m.faces) > 100
        # Each visual sits at its link frame (the URDF's visual origins are identity here).
        assert np.allclose(T, poses[lm.link], atol=1e-9)
    top = max(m.bounds[1][2] for m in meshes)
    assert 0.9 < top < 1.4  # an iiwa 14 stands ~1.3 m tall, leaning forward less


def test_bad_joint_vector_is_a_clear_error(robot):
    with pytest.raises(YodoError):
        robot.frame_poses(np.zeros(6))
    with pytest.raises(YodoError):
        robot.frame_poses(np.full(7, np.nan))
    with pytest.raises(YodoError):
        robot.link_pose(np.zeros(7), "no_such_link")


# --- the cell's arm: 7 joints, compliance and fingers locked --------------------------------

@pytest.fixture(scope="module")
def arm():
    base = np.eye(4)
    base[:3, :3] = pin.utils.rpyToMatrix(0.0, 0.0, 0.3)  # a turned base exercises the world axes
    base[:3, 3] = (-0.55, 0.05, 0.01)
    return ArmModel(world_T_base=base, gripper_opening_m=0.03)


def test_arm_is_the_cell_robot_with_locked_gripper(arm):
    spec = GripperSpec()
    assert arm.nq == 7 and arm.joint_names == [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
    full = RobotModel(cell_robot_urdf(), world_T_base=arm.world_T_base, geometry="collision")
    assert full.nq == 13
    q = np.random.default_rng(0).uniform(*arm.joint_limits)
    q_full = np.concatenate([q, np.zeros(4), [0.015, 0.015]])  # compliance at rest, fingers
    assert np.allclose(arm.fk(q), full.link_pose(q_full, "tcp"), atol=1e-9)
    # The TCP sits flange_to_tcp beyond the flange's face, along the flange's z axis.
    flange = arm.fk(q, "lbr_iiwa_link_7")
    reach = FLANGE_OFFSET_M + spec.flange_to_tcp_m
    assert np.allclose(arm.fk(q)[:3, 3], flange[:3, 3] + reach * flange[:3, 2])
    # The gripper's boxes are meshes too, posed like the full model's: perception can remove them.
    names = [lm.name for lm in arm.links]
    assert {"gripper_base_0", "finger_left_link_0", "finger_right_link_0"} <= set(names)
    posed = dict(zip(names, arm.posed_meshes(q)))
    for lm, m in zip(full.links, full.posed_meshes(q_full)):
        assert np.allclose(posed[lm.name].bounds, m.bounds, atol=1e-9), lm.name
    left, right = posed["finger_left_link_0"], posed["finger_right_link_0"]
    gap = np.linalg.norm(left.centroid - right.centroid) - spec.finger_size_m[1]
    assert gap == pytest.approx(0.03, abs=1e-9)


def test_jacobian_matches_finite_differences(arm):
    rng = np.random.default_rng(1)
    eps = 1e-6
    for frame in ("tcp", "lbr_iiwa_link_5"):
        q = rng.uniform(*arm.joint_limits)
        T0 = arm.fk(q, frame)
        numeric = np.zeros((6, 7))
        for i in range(7):
            T1 = arm.fk(q + eps * np.eye(7)[i], frame)
            numeric[:3, i] = (T1[:3, 3] - T0[:3, 3]) / eps
            numeric[3:, i] = pin.log3(T1[:3, :3] @ T0[:3, :3].T) / eps  # world-axes rotation
        assert np.allclose(arm.jacobian(q, frame), numeric, atol=1e-5), frame


def test_ik_reaches_reachable_targets(arm):
    rng = np.random.default_rng(2)
    lo, hi = arm.joint_limits
    for k in range(20):
        target = arm.fk(rng.uniform(lo, hi))
        r = arm.ik(target, seed=k)
        assert r.success, (k, r.position_error_m, r.rotation_error_rad)
        assert np.all(r.q >= lo) and np.all(r.q <= hi)
        reached = arm.fk(r.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-4
        assert np.linalg.norm(pin.log3(reached[:3, :3].T @ target[:3, :3])) < 1e-3
        assert r.position_error_m < 1e-4 and r.rotation_error_rad < 1e-3


def test_ik_reports_an_unreachable_target(arm):
    target = np.eye(4)
    target[:3, 3] = arm.world_T_base[:3, 3] + (2.0, 0.0, 0.3)
    r = arm.ik(target, config=IKConfig(restarts=5))
    assert not r.success and r.attempts == 6
    assert r.position_error_m > 0.5
    assert np.all(np.isfinite(r.q))


def test_ik_is_deterministic_and_honours_accept(arm):
    target = arm.fk(np.array([0.3, 0.8, -0.2, -1.2, 0.1, 0.9, 0.4]))
    a, b = arm.ik(target, seed=5), arm.ik(target, seed=5)
    assert np.array_equal(a.q, b.q)
    # Refusing every elbow-up solution forces another branch of the redundant arm.
    r = arm.ik(target, seed=5, accept=lambda q: q[3] > 0)
    assert r.success and r.q[3] > 0 and r.attempts > 1
    never = arm.ik(target, seed=5, config=IKConfig(restarts=3), accept=lambda q: False)
    assert not never.success and never.attempts == 4


def test_arm_bad_input_is_a_clear_error(arm):
    bad_calls = {
        "13 joint values": lambda: arm.fk(np.zeros(13)),
        "NaN joints": lambda: arm.jacobian(np.full(7, np.nan)),
        "3x3 target": lambda: arm.ik(np.eye(3)),
        "NaN target": lambda: arm.ik(np.full((4, 4), np.nan)),
        "unknown frame": lambda: arm.fk(np.zeros(7), "no_such_frame"),
        "opening beyond the stroke": lambda: ArmModel(gripper_opening_m=0.2),
    }
    for what, call in bad_calls.items():
        with pytest.raises(YodoError):
            call()
            pytest.fail(what)
