"""The simulated hand on its D6 compliance joint reads out as the cell's URDF says."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.robot.cell_urdf import FINGER_LINKS, GRIPPER_LINK, TCP_LINK, cell_robot_urdf
from yodo.robot.kinematics import RobotModel

FRAMES = (GRIPPER_LINK, TCP_LINK, *FINGER_LINKS, "lbr_iiwa_link_7")


def _assert_frames_match_the_urdf(env, atol_m=2e-6):
    model = RobotModel(cell_robot_urdf(env.agent.spec))
    q = env.agent.full_qpos()
    for name in FRAMES:
        np.testing.assert_allclose(env.agent.link_pose(name), model.link_pose(q, name),
                                   atol=atol_m, err_msg=name)


def test_the_arm_and_the_hand_are_separate_articulations(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0)
    assert len(env.agent.robot.links) == 8  # base and 7 arm links, to the flange
    assert [link.name for link in env.agent.gripper.hand.links] == [GRIPPER_LINK, *FINGER_LINKS]
    _assert_frames_match_the_urdf(env)
    np.testing.assert_allclose(env.agent.finger_qpos(), env.agent.spec.half_stroke_m, atol=1e-6)
    np.testing.assert_allclose(env.agent.compliance_qpos(), 0.0, atol=1e-6)


def test_readings_follow_the_urdf_with_the_device_deflected_and_the_fingers_moved(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0)
    q = env.agent.arm_qpos()
    body = env.agent.gripper.body
    x, y = env.agent.link_pose("lbr_iiwa_link_7")[:3, :2].T
    env.command(q, 0.008)
    for _ in range(125):  # 0.5 s of a sideways push and a twist on the hand (PhysX clears a
        body.add_force_torque(2.0 * x - 1.0 * y, 0.3 * x + 0.2 * y)  # force after each step)
        env.scene.px.step()
    c = env.agent.compliance_qpos()
    assert c[0] > 3e-4 and c[1] < -1.5e-4 and c[2] > 3e-4 and c[3] > 3e-4, c
    np.testing.assert_allclose(env.agent.finger_qpos(), 0.008, atol=2e-4)
    _assert_frames_match_the_urdf(env, atol_m=2e-5)


def test_the_device_is_a_spring_of_its_lateral_stiffness(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0)
    q = env.agent.arm_qpos()
    force = 3.0  # N along the flange's x axis: 1 mm at 3000 N/m
    flange = env.agent.link_pose("lbr_iiwa_link_7")
    env.command(q, env.agent.spec.half_stroke_m)
    for _ in range(500):  # 2 s (PhysX clears a force after each step)
        env.agent.gripper.body.add_force_torque(force * flange[:3, 0], [0.0, 0.0, 0.0])
        env.scene.px.step()
    k = env.agent.cell.compliance_lateral_stiffness
    assert env.agent.compliance_qpos()[0] == pytest.approx(force / k, rel=0.1)


def test_closed_fingers_hold_a_gear_near_the_middle(make_env):
    """The fingers' springs push until their forces balance, which centres the part between
    them, as the real gripper's rack and pinion does. Not exactly: PhysX's implicit drives lose
    static force in proportion to their damping when other constraints hold them, so at the
    gears' grip the fingers end some 0.9 N (0.9 mm) apart (``yodo.sim.cell``)."""
    from yodo.sim.tasks.base import to_sapien_pose

    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear1", clearance_mm=0.5))
    tcp = env.agent.link_pose("tcp")
    middle = np.mean(env.episode.instance["bounds_m"], axis=0)
    placed = np.eye(4)
    placed[:3, 3] = tcp[:3, 3] - middle + tcp[:3, 1] * 3e-3  # 3 mm off centre
    env.object_actor.pose = to_sapien_pose(placed)
    q = env.agent.arm_qpos()
    for _ in range(50):
        env.command(q, 0.0)
    fingers = env.agent.finger_qpos()
    assert env.gripper_touches_object()
    assert abs(fingers[0] - fingers[1]) < 1.5e-3
    # The joint states a policy reads say where the gear sits along the closing axis: midway
    # between the pads (its rim is round but for its teeth).
    obs = env.observe()
    np.testing.assert_allclose(obs.finger_qpos, fingers)
    assert obs.gripper_opening_m == pytest.approx(fingers.sum())
    centre = (np.linalg.inv(env.agent.link_pose("tcp")) @ env.object_pose @ [*middle, 1.0])[:3]
    assert abs(centre[1] - (fingers[0] - fingers[1]) / 2) < 0.15e-3
    assert abs(centre[1]) > 0.15e-3  # where the gripper's own centring left it


def test_the_state_observation_is_the_urdfs_13_joints_and_9_rates(make_env):
    import gymnasium as gym

    from yodo.sim.tasks.base import TaskConfig

    env = make_env("YODO-GearInsertion-v1")  # for its assets folder
    state_env = gym.make("YODO-GearInsertion-v1", obs_mode="state_dict",
                         task=TaskConfig(assets_dir=env.task.assets_dir))
    try:
        obs, _ = state_env.reset(seed=0)
        agent = state_env.unwrapped.agent
        q = agent.arm_qpos()
        half = agent.spec.half_stroke_m
        action = np.concatenate([q, [2 * 0.01 / half - 1]]).astype(np.float32)  # 10 mm, normalised
        dt = 1.0 / state_env.unwrapped.task.cell.control_hz
        obs, *_ = state_env.step(action)
        before = obs["agent"]["qpos"][0].numpy().astype(np.float64)
        obs, *_ = state_env.step(action)
        qpos, qvel = (obs["agent"][k][0].numpy().astype(np.float64) for k in ("qpos", "qvel"))
        assert qpos.shape == (13,) and qvel.shape == (9,)  # arm and fingers, not the device
        np.testing.assert_allclose(qpos, agent.full_qpos(), atol=1e-6)
        # The fingers closing: their rates match their motion over the step.
        np.testing.assert_allclose(qvel[-2:], (qpos[-2:] - before[-2:]) / dt, rtol=0.5, atol=1e-3)
        assert qvel[-1] < -1e-3
    finally:
        state_env.close()
