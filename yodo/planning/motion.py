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


# Knot spacing of ``ArmMotion.move_line``: TCP travel and turn, and control steps.
LINE_KNOT_M = 0.005
LINE_KNOT_RAD = 0.05
LINE_KNOT_STEPS = 10
# Knots are few, so each is solved ten times tighter than a plain IK query: the joints between
# them then follow the line to micrometres.
LINE_KNOT_IK = IKConfig(position_tolerance_m=1e-5, rotation_tolerance_rad=1e-4, restarts=0,
                        max_iterations=150)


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


def rot(axis: str, angle: float) -> np.ndarray:
    """The 3x3 rotation by angle (radians) about a named axis ("x", "y", "z")."""
    return Rotation.from_euler(axis, angle).as_matrix()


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
           restarts: int = 0, config: IKConfig | None = None):
        cfg = config or IKConfig(restarts=restarts, max_iterations=150)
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

    def move_line(self, world_T_tcp, speed: float, *, q_end=None) -> None:
        """Straight-line Cartesian motion of the TCP (the Jacobian steering of the paper's
        insertion phase): damped least squares solves knots along the line, each from the
        last, and the control steps between knots interpolate the joints.

        Where a knot has no solution (a joint limit in the way), the joints go straight to
        q_end (a solution of the end pose the caller has checked) or to the nearest IK solution
        of the end pose.

        Knots lie at most ``LINE_KNOT_M`` / ``LINE_KNOT_RAD`` and ``LINE_KNOT_STEPS`` control
        steps apart. Between two knots that close the joint-space chord leaves the line by a
        second-order term of a few micrometres (``tests/planning/test_motion.py`` bounds it),
        and solving every control step instead cost as much as the rest of the oracle's
        motions together.
        """
        steps, knots = self._line_knots(self.q, world_T_tcp, speed)
        q_from, s_from, k = self.q, 0.0, 0
        for j, target in enumerate(knots, start=1):
            s = j / len(knots)
            res = self.ik(target, q_from, config=LINE_KNOT_IK)
            if not res.success:
                here = self.q
                end = q_end if q_end is not None else self._joint_space_end(world_T_tcp, here)
                for u in np.linspace(0, 1, steps - k + 1)[1:]:
                    self.send((1 - u) * here + u * end)
                return
            last = steps if j == len(knots) else int(np.floor(s * steps + 1e-9))
            for k in range(k + 1, last + 1):
                u = (k / steps - s_from) / (s - s_from)
                self.send((1 - u) * q_from + u * res.q)
            q_from, s_from = res.q, s

    def line_reachable(self, q, world_T_tcp, speed: float) -> bool:
        """Whether ``move_line`` from joints q would get to world_T_tcp (it sends nothing)."""
        return self.line_end(q, world_T_tcp, speed) is not None

    def line_end(self, q, world_T_tcp, speed: float) -> np.ndarray | None:
        """The joints ``move_line`` from q would end at (None: it would not get there); it
        sends nothing."""
        _, knots = self._line_knots(q, world_T_tcp, speed)
        for target in knots:
            res = self.ik(target, q, config=LINE_KNOT_IK)
            if not res.success:
                try:
                    return self._joint_space_end(world_T_tcp, q)
                except MotionFailure:
                    return None
            q = res.q
        return np.asarray(q, np.float64)

    def _line_knots(self, q, world_T_tcp, speed: float) -> tuple[int, list[np.ndarray]]:
        """(control steps, knot poses) of the straight line from FK(q) to world_T_tcp."""
        start = self.arm.fk(q)
        dist = np.linalg.norm(world_T_tcp[:3, 3] - start[:3, 3])
        ang = Rotation.from_matrix(start[:3, :3].T @ world_T_tcp[:3, :3]).magnitude()
        steps = max(1, int(np.ceil(max(dist / speed, ang / 0.5) / self.control_period_s)))
        knots = int(min(steps, max(np.ceil(dist / LINE_KNOT_M), np.ceil(ang / LINE_KNOT_RAD),
                                   np.ceil(steps / LINE_KNOT_STEPS), 1)))
        slerp = Slerp([0, 1], Rotation.from_matrix([start[:3, :3], world_T_tcp[:3, :3]]))
        # All knots' orientations at once: one scipy call per knot costs as much as its IK.
        rotations = slerp(np.arange(1, knots + 1) / knots).as_matrix()
        fractions = np.arange(1, knots + 1) / knots
        return steps, [pose(R, (1 - s) * start[:3, 3] + s * world_T_tcp[:3, 3])
                       for R, s in zip(rotations, fractions)]

    def _joint_space_end(self, world_T_tcp, q) -> np.ndarray:
        """Where the straight line runs into a joint limit: an IK solution of the end pose
        near q, to interpolate the joints to instead (no swing through the workspace)."""
        res = self.ik(world_T_tcp, q, restarts=5)
        if not res.success or np.abs(res.q - q).max() > 1.0:
            raise MotionFailure("planning_failed", "Cartesian step left the workspace")
        return res.q

    def gripper(self, opening: float, seconds: float) -> None:
        """Command the finger half-opening and hold the arm still for a while."""
        self.send(self.q, opening)
        self.hold(seconds - self.control_period_s)
