"""The arm's forward kinematics (pinocchio) against pybullet's, and its meshes."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.errors import YodoError
from yodo.robot.kinematics import RobotModel, kuka_iiwa_urdf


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
