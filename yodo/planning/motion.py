"""Arm motions a policy commands: plan to a keypose, move the TCP along a line, open or close.

Everything here works from the robot's model and joint targets; the simulator is reached only
through the ``command(q, opening)`` callable a runner passes in (one control step towards arm
joint targets and a finger half-opening), so policies that must not read ground truth can use
it as the privileged oracle does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from yodo.planning.rrt import PlannerConfig, plan
from yodo.planning.trajectory import time_parameterize
from yodo.robot.collision import CollisionChecker
from yodo.robot.kinematics import ArmModel, IKConfig


class MotionFailure(Exception):
    """A motion that cannot be made; ``reason`` is a trial failure reason (planning_failed)."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


@dataclass
class ArmMotion:
    """Joint-target motions of the arm at the control rate, from the commanded state ``q``."""

    arm: ArmModel
    command: Callable[[np.ndarray, float], None]
    control_period_s: float
    q: np.ndarray  # the last commanded arm joints
    opening: float  # the last commanded finger half-opening
    seed: int = 0
    planner_budget_s: float = 3.0
    speed_scale: float = 0.5  # of the arm's velocity and acceleration limits on planned paths
    plan_s: list = field(default_factory=list)  # wall time of every plan

    def send(self, q, opening: float | None = None) -> None:
        if opening is not None:
            self.opening = float(opening)
        self.q = np.asarray(q, np.float64)
        self.command(self.q, self.opening)

    def hold(self, seconds: float) -> None:
        for _ in range(max(1, round(seconds / self.control_period_s))):
            self.send(self.q)

    def ik(self, world_T_tcp, q_seed, *, checker: CollisionChecker | None = None,
           restarts: int = 0):
        cfg = IKConfig(restarts=restarts, max_iterations=150)
        if checker is None:
            return self.arm.ik(world_T_tcp, q_seed=q_seed, seed=self.seed, config=cfg)
        return checker.ik_collision_free(world_T_tcp, q_seed=q_seed, seed=self.seed, config=cfg)

    def move_free(self, world_T_tcp, checker: CollisionChecker, q_goal=None) -> None:
        """Plan in joint space (OMPL) to an IK solution of the target (or q_goal), then follow
        the time-parameterised path."""
        if q_goal is None:
            goal = self.ik(world_T_tcp, self.q, checker=checker, restarts=30)
            if not goal.success:
                raise MotionFailure("planning_failed", "no collision-free IK for the target")
            q_goal = goal.q
        result = plan(checker, self.q, q_goal,
                      PlannerConfig(time_budget_s=self.planner_budget_s, seed=self.seed))
        self.plan_s.append(result.plan_s)
        if not result.success:
            raise MotionFailure("planning_failed", result.reason)
        traj = time_parameterize(result.path, control_period_s=self.control_period_s,
                                 velocity_limits=self.arm.velocity_limits * self.speed_scale,
                                 acceleration_limits=self.arm.acceleration_limits * self.speed_scale)
        for q in traj.q[1:]:
            self.send(q)

    def move_line(self, world_T_tcp, speed: float) -> None:
        """Straight-line Cartesian motion of the TCP, each step solved by damped least squares
        from the last (the Jacobian steering of the paper's insertion phase)."""
        start = self.arm.fk(self.q)
        dist = np.linalg.norm(world_T_tcp[:3, 3] - start[:3, 3])
        ang = Rotation.from_matrix(start[:3, :3].T @ world_T_tcp[:3, :3]).magnitude()
        steps = max(1, int(np.ceil(max(dist / speed, ang / 0.5) / self.control_period_s)))
        slerp = Slerp([0, 1], Rotation.from_matrix([start[:3, :3], world_T_tcp[:3, :3]]))
        # All steps' orientations at once: one scipy call per step costs as much as its IK.
        rotations = slerp(np.arange(1, steps + 1) / steps).as_matrix()
        q = self.q
        for k in range(1, steps + 1):
            s = k / steps
            target = pose(rotations[k - 1], (1 - s) * start[:3, 3] + s * world_T_tcp[:3, 3])
            res = self.ik(target, q)
            if not res.success:
                self._finish_in_joint_space(world_T_tcp, q, steps - k + 1)
                return
            q = res.q
            self.send(q)

    def _finish_in_joint_space(self, world_T_tcp, q, steps: int) -> None:
        """Where the straight line runs into a joint limit, interpolate the joints instead to
        an IK solution of the end pose, if one lies nearby (no swing through the workspace)."""
        res = self.ik(world_T_tcp, q, restarts=5)
        if not res.success or np.abs(res.q - q).max() > 1.0:
            raise MotionFailure("planning_failed", "Cartesian step left the workspace")
        for s in np.linspace(0, 1, steps + 1)[1:]:
            self.send((1 - s) * q + s * res.q)

    def gripper(self, opening: float, seconds: float) -> None:
        """Command the finger half-opening and hold the arm still for a while."""
        self.send(self.q, opening)
        self.hold(seconds - self.control_period_s)
