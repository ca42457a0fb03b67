from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yodo.errors import ConfigError
from yodo.robot.cell_urdf import FINGER_LINKS, TCP_LINK
from yodo.sim.camera import sapien_pose_matrix
from yodo.trials.disturbance import DisturbanceConfig, Push, validate


class _Env:
    """Just what a push touches: the clock, the grip, the hand's frames and the object."""

    def __init__(self):
        self.elapsed_s, self.held = 0.0, True
        tcp = np.eye(4)
        tcp[:3, :3] = Rotation.from_euler("x", 180, degrees=True).as_matrix()  # pointing down
        tcp[:3, 3] = [0.5, 0.0, 0.2]
        frames = {TCP_LINK: tcp}
        for name, y in zip(FINGER_LINKS, (-0.02, 0.02)):
            frames[name] = np.eye(4)
            frames[name][:3, 3] = [0.5, y, 0.22]
        self.agent = SimpleNamespace(gripper=SimpleNamespace(frame_pose=frames.get))
        self.body = SimpleNamespace(linear_velocity=np.ones(3), angular_velocity=np.ones(3))
        self.object_actor = SimpleNamespace(pose=None, find_component_by_type=lambda _: self.body)
        self.object_pose = np.eye(4)
        self.object_pose[:3, 3] = [0.5, 0.01, 0.19]

    def gripper_touches_object(self):
        return self.held


def test_the_push_turns_the_object_about_the_closing_axis_and_slides_it_out_once():
    env, policy = _Env(), SimpleNamespace(phase="transport")
    push = Push(env, policy, DisturbanceConfig(), seed=7)
    push()
    assert push.applied_s is None  # not before CatBC
    policy.phase = "catbc"
    push()  # CatBC starts: the delay runs from here
    env.elapsed_s = push.delay_s - 0.01
    push()
    assert push.applied_s is None
    env.elapsed_s = push.delay_s + 0.01
    push()
    assert push.applied_s == env.elapsed_s
    moved = sapien_pose_matrix(env.object_actor)
    before = env.object_pose
    # The turn is about the closing axis (world y): the object's y stays, its axis tilts by the angle.
    assert abs(moved[1, 3] - before[1, 3]) < 1e-9
    tilt = np.degrees(np.arccos(np.clip(moved[:3, 2] @ before[:3, 2], -1, 1)))
    assert abs(tilt - abs(push.angle_deg)) < 1e-4 and 6.0 <= abs(push.angle_deg) <= 12.0
    assert np.allclose(env.body.linear_velocity, 0) and np.allclose(env.body.angular_velocity, 0)
    env.object_actor.pose = None
    env.elapsed_s += 1.0
    push()
    assert env.object_actor.pose is None  # once
    rec = push.record()
    assert rec["applied"] and rec["angle_deg"] == push.angle_deg and 0 <= rec["slide_mm"] <= 3.0


def test_every_method_meets_the_same_push_and_none_without_a_grip():
    a, b = (Push(_Env(), SimpleNamespace(phase="catbc"), DisturbanceConfig(), seed=3) for _ in range(2))
    assert (a.delay_s, a.angle_deg, a.slide_m) == (b.delay_s, b.angle_deg, b.slide_m)
    assert Push(_Env(), None, DisturbanceConfig(), seed=4).angle_deg != a.angle_deg
    env = _Env()
    env.held = False
    push = Push(env, SimpleNamespace(phase="catbc"), DisturbanceConfig(delay_s=(0.0, 0.0)), seed=3)
    push()
    assert push.applied_s is None and not push.record()["applied"]


def test_impossible_pushes_are_refused():
    with pytest.raises(ConfigError, match="disturbance.delay_s"):
        validate(DisturbanceConfig(delay_s=(0.5, 0.1)))
    with pytest.raises(ConfigError, match="45"):
        validate(DisturbanceConfig(angle_deg=(10.0, 90.0)))
