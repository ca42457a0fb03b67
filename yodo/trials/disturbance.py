"""The external disturbance of the paper's Fig. 5(e), done by the trial harness, never by a
policy: during CatBC a seeded push displaces the object in the hand.

``delay_s`` after the policy starts its CatBC phase (the keypose reached, the object still some
centimetres clear of the receptacle) and while the fingers hold it, the object is turned about
an axis parallel to the fingers' closing axis, through the TCP, by a seeded angle, and slid
along the hand's approach axis, out of the hand. Both keep every point's coordinate along the
closing axis, so nothing is pushed into a pad; the grip then holds it where it was put. The
push is drawn from the trial's placement seed alone, so every method meets the same one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from yodo.errors import require


@dataclass
class DisturbanceConfig:
    enabled: bool = False
    delay_s: tuple[float, float] = (0.1, 0.4)  # after CatBC starts, uniform
    angle_deg: tuple[float, float] = (6.0, 12.0)  # the turn's magnitude, uniform; either sign
    slide_mm: tuple[float, float] = (0.0, 3.0)  # along the approach axis, out of the hand


def validate(cfg: DisturbanceConfig, prefix: str = "disturbance") -> None:
    for name, lo in (("delay_s", 0.0), ("angle_deg", 0.0), ("slide_mm", 0.0)):
        a, b = getattr(cfg, name)
        require(math.isfinite(a) and math.isfinite(b) and lo <= a <= b, f"{prefix}.{name}",
                f"must be a range [low, high] with {lo} <= low <= high, got {[a, b]}")
    require(cfg.angle_deg[1] <= 45.0, f"{prefix}.angle_deg", "must stay within 45 degrees")


class Push:
    """A control listener of the harness: the push of one trial, once."""

    def __init__(self, env, policy, cfg: DisturbanceConfig, seed: int):
        rng = np.random.default_rng([int(seed), 0x9E3779B9])
        self.env, self.policy = env, policy
        self.delay_s = float(rng.uniform(*cfg.delay_s))
        self.angle_deg = float(rng.choice([-1.0, 1.0]) * rng.uniform(*cfg.angle_deg))
        self.slide_m = float(rng.uniform(*cfg.slide_mm)) * 1e-3
        self._since = None
        self.applied_s = None

    def __call__(self) -> None:
        if self.applied_s is not None or getattr(self.policy, "phase", None) != "catbc":
            return
        now = self.env.elapsed_s
        self._since = now if self._since is None else self._since
        if now - self._since >= self.delay_s and self.env.gripper_touches_object():
            self.apply()
            self.applied_s = now

    def apply(self) -> None:
        import sapien

        from yodo.robot.cell_urdf import FINGER_LINKS, TCP_LINK
        from yodo.sim.tasks.base import to_sapien_pose

        gripper = self.env.agent.gripper
        tcp = gripper.frame_pose(TCP_LINK)
        left, right = (gripper.frame_pose(n)[:3, 3] for n in FINGER_LINKS)
        axis = (right - left) / np.linalg.norm(right - left)
        R = Rotation.from_rotvec(axis * math.radians(self.angle_deg)).as_matrix()
        move = np.eye(4)
        move[:3, :3] = R
        move[:3, 3] = tcp[:3, 3] - R @ tcp[:3, 3] + tcp[:3, 2] * self.slide_m
        self.env.object_actor.pose = to_sapien_pose(move @ self.env.object_pose)
        body = self.env.object_actor.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        body.linear_velocity = np.zeros(3)
        body.angular_velocity = np.zeros(3)

    def record(self) -> dict:
        return dict(applied=self.applied_s is not None, t_s=self.applied_s, angle_deg=self.angle_deg,
                    slide_mm=self.slide_m * 1e3, delay_s=self.delay_s)
