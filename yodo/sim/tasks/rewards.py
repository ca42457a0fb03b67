"""Staged dense rewards of the three tasks, in the style of ManiSkill's ``PegInsertionSide``.

Five stages, each worth up to 1, on the object's box centre ``c`` and its axis (a task's
``RewardGoal``: where the centre ends in the receptacle frame, which object axis must point
along which receptacle axis, and whether the object is flip-symmetric about it):

- reach: 1 - tanh(10 |tcp - c|);
- grasp: 1 while the gripper holds the object (``held``: both fingers stopped short of their
  target with the TCP inside the object's box);
- lift: while grasped, the object's clearance over the table (its box's lowest corner), up
  to ``LIFT_M``;
- align: while grasped, axis agreement (1 at 0 degrees, 0 at 90) times
  1 - tanh(5 d), d the centre's distance to the keypose above the goal (``KEYPOSE_M``, the
  paper's 5 cm) or to the goal, whichever is nearer;
- insert: 1 - |c - goal| / ``KEYPOSE_M`` once the object is engaged: within ``ENGAGED_M``
  (a little past the keypose) of its goal with its axis within ``ENGAGED_DEG``.

An engaged object earns reach, grasp and lift in full whether or not it is held, so letting go
of an inserted object loses nothing. Success is the maximum, ``MAX_REWARD`` (5);
``normalized_dense`` divides by it. Every term is ground truth: the reward is the harness's,
as ManiSkill's are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from yodo.sim.tasks.checks import box_centre, box_lowest

MAX_REWARD = 5.0
LIFT_M = 0.02
KEYPOSE_M = 0.05
ENGAGED_M = 0.06
ENGAGED_DEG = 20.0
HELD_GAP_M = 1e-3
HELD_MARGIN_M = 5e-3


@dataclass(frozen=True)
class RewardGoal:
    centre_m: np.ndarray  # (3,) the object's box centre at the goal, receptacle frame
    object_axis: np.ndarray  # (3,) unit, in the object's frame
    goal_axis: np.ndarray  # (3,) unit, in the receptacle frame
    symmetric: bool  # the object is flip-symmetric about the axis (a gear)


def held(tcp_m, world_T_object, bounds_m, finger_qpos, opening_target_m: float) -> bool:
    """Whether the gripper holds the object: both fingers stopped at least ``HELD_GAP_M`` short
    of their target, with the TCP (between the pads) inside the object's box grown by
    ``HELD_MARGIN_M``. Geometry, not contacts: scanning PhysX's contacts cost as much as the
    physics of a step (docs/gym_envs.md)."""
    if min(finger_qpos) < opening_target_m + HELD_GAP_M:
        return False
    R, t = world_T_object[:3, :3], world_T_object[:3, 3]
    p = (R.T @ (np.asarray(tcp_m, np.float64) - t)).tolist()  # the TCP in the object's frame
    lo, hi = np.asarray(bounds_m, np.float64).tolist()
    return all(lo[i] - HELD_MARGIN_M <= p[i] <= hi[i] + HELD_MARGIN_M for i in range(3))


def stage_terms(*, tcp_m, world_T_object, world_T_receptacle, bounds_m, goal: RewardGoal,
                grasped: bool) -> dict[str, float]:
    """Each stage's reward in [0, 1] (module docstring)."""
    R_obj, R = world_T_object[:3, :3], world_T_receptacle[:3, :3]
    c = R_obj @ box_centre(bounds_m) + world_T_object[:3, 3]
    c_goal = R @ goal.centre_m + world_T_receptacle[:3, 3]
    cos = float((R_obj @ goal.object_axis) @ (R @ goal.goal_axis))  # unit axes
    angle = math.degrees(math.acos(max(-1.0, min(1.0, abs(cos) if goal.symmetric else cos))))
    d_goal = math.dist(c, c_goal)
    engaged = d_goal < ENGAGED_M and angle < ENGAGED_DEG
    held = grasped or engaged
    axis_score = max(0.0, 1.0 - angle / 90.0)
    near = min(math.dist(c, c_goal + (0.0, 0.0, KEYPOSE_M)), d_goal)
    clearance = box_lowest(bounds_m, R_obj[2]) + float(world_T_object[2, 3])  # the table top: z = 0
    return dict(
        reach=1.0 if engaged else 1.0 - math.tanh(10.0 * math.dist(tcp_m, c)),
        grasp=1.0 if held else 0.0,
        lift=1.0 if engaged else float(grasped) * min(1.0, max(0.0, clearance / LIFT_M)),
        align=float(held) * axis_score * (1.0 - math.tanh(5.0 * near)),
        insert=float(engaged) * max(0.0, 1.0 - d_goal / KEYPOSE_M),
    )


def dense_reward(terms: dict[str, float], success: bool) -> float:
    return MAX_REWARD if success else float(sum(terms.values()))
