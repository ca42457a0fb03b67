"""The robot's pixels from its kinematics against the camera's ground-truth labels."""

from __future__ import annotations

import numpy as np

from yodo.perception.robot_mask import RobotMasker
from yodo.robot.kinematics import ArmModel
from yodo.sim.cell import HOME_QPOS
from yodo.policy.grasp import TOOL_DOWN
from yodo.sim.oracle_stage import make_env


def _open_fingers_over_a_gear(env):
    """The open fingers 12 mm above a lying gear's top face, astride it: (gear pose, IK, obs)."""
    env.reset(seed=3, options=dict(instance="gear1", clearance_mm=5.0))
    obj = env.object_pose
    target = np.eye(4)
    target[:3, :3] = TOOL_DOWN
    target[:3, 3] = obj[:3, 3] + [0.0, 0.0, env.episode.instance["extents_m"][2] + 0.012
                                  + env.agent.spec.pad_height_m / 2]
    ik = ArmModel(env.agent.spec).ik(target, q_seed=HOME_QPOS)
    assert ik.success
    env.agent.place(ik.q, env.agent.spec.half_stroke_m)
    return obj, ik, env.observe()


def test_the_mask_covers_the_arm_and_spares_the_object_beneath_it(assets_dir):
    env = make_env("gear_insertion", assets_dir=assets_dir)
    try:
        obj, ik, obs = _open_fingers_over_a_gear(env)
        camera, _ = env._camera
        ids = camera.actor_ids()
        seg = obs.frame.segmentation
        robot = np.isin(seg, [v for k, v in ids.items() if k.startswith("robot/")])
        gear = seg == ids["object"]
        assert gear.sum() > 300 and robot.sum() > 5000
        mask = RobotMasker(env.agent.spec).mask(obs.frame, obs.arm_qpos, obs.gripper_opening_m)
        assert (mask & robot).sum() >= 0.99 * robot.sum()
        assert (mask & gear).sum() <= 0.02 * gear.sum()
        # Within a region: the same pixels there, none outside.
        roi = (200, 150, 400, 330)
        part = RobotMasker(env.agent.spec).mask(obs.frame, obs.arm_qpos, obs.gripper_opening_m,
                                                roi)
        inside = np.zeros_like(part)
        inside[150:331, 200:401] = True
        assert np.array_equal(part, mask & inside)
    finally:
        env.close()


def test_in_view_foretells_what_the_camera_sees_of_an_object_the_arm_may_hide(assets_dir):
    import trimesh

    env = make_env("gear_insertion", assets_dir=assets_dir)
    try:
        obj, ik, obs = _open_fingers_over_a_gear(env)
        arm = ArmModel(env.agent.spec)
        K, cam = obs.frame.intrinsics, obs.frame.world_T_camera
        opening = obs.gripper_opening_m
        masker = RobotMasker(env.agent.spec)
        gear = trimesh.load(env._root / env.episode.instance["mesh"], force="mesh")
        gear.apply_transform(obj)
        seen = (obs.frame.segmentation == env._camera[0].actor_ids()["object"]).sum()
        assert abs(masker.in_view(K, cam, obs.arm_qpos, opening, gear) - seen) <= 0.1 * seen
        # A ball behind the hand as the camera sees it: hidden there, in view with the arm away.
        hand = arm.fk(ik.q)[:3, 3] + [0.0, 0.0, 0.05]
        ray = (hand - cam[:3, 3]) / np.linalg.norm(hand - cam[:3, 3])
        ball = trimesh.creation.icosphere(radius=0.01)
        ball.apply_translation(hand + 0.15 * ray)
        away = masker.in_view(K, cam, HOME_QPOS, opening, ball)
        assert away > 100
        assert masker.in_view(K, cam, ik.q, opening, ball) < 0.2 * away
        ball.apply_translation([0.0, 5.0, 0.0])  # out of the picture
        assert masker.in_view(K, cam, HOME_QPOS, opening, ball) == 0
    finally:
        env.close()
