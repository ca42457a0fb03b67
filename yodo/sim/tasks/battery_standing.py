"""YODO-BatteryStanding-v1: stand a battery upright on a small cylindrical platform (Sec. V-C).

The battery starts on its side on the table. Success, after release and settling: the cell's
axis is within 10 degrees of vertical, its lowest point rests on the platform's top face, its
axis passes over the platform's top disc, and it stands on its negative end (on its nub it is
"reversed": in any holder a cell's negative end goes down, and the paper's demonstration
stands it so).
"""

from __future__ import annotations

import math

import numpy as np
from mani_skill.utils.registration import register_env

from yodo.sim.tasks.base import YodoTaskEnv, yaw_pose
from yodo.sim.tasks.rewards import RewardGoal
from yodo.sim.tasks.checks import TILT_LIMIT_DEG, box_centre, box_lowest

MM = 1e-3
ON_TOP_TOLERANCE_M = 2e-3
SIDE_DOWN = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # cell axis along world y


def on_its_side(instance: dict, xy, yaw) -> np.ndarray:
    """A cell lying on the table, its axis horizontal (where both battery tasks start)."""
    r = instance["extents_m"][0] / 2
    return yaw_pose(xy[0], xy[1], r, yaw, SIDE_DOWN)


def battery_standing_verdict(platform_T_battery: np.ndarray, battery: dict,
                             platform: dict) -> tuple[bool, str]:
    """In scalars where it can be: the gym API checks it at every control step."""
    T = np.asarray(platform_T_battery, np.float64)
    top = platform["params"]["height_mm"] * MM
    radius = platform["params"]["diameter_mm"] / 2 * MM
    tilt = math.degrees(math.acos(min(1.0, abs(float(T[2, 2])))))  # the cell's axis to vertical
    bounds = np.asarray(battery["bounds_m"], np.float64)
    lowest = box_lowest(bounds, T[2, :3]) + float(T[2, 3])
    centre = T[:3, :3] @ box_centre(bounds) + T[:3, 3]
    over = math.hypot(centre[0], centre[1]) <= radius
    if lowest < top - 5e-3:
        return False, "dropped"
    if tilt > TILT_LIMIT_DEG:
        return False, "tilted"
    if over and abs(lowest - top) <= ON_TOP_TOLERANCE_M:
        # Standing on its positive end (the nub): in any holder a cell's negative end goes down.
        if platform_T_battery[2, 2] < 0:
            return False, "reversed"
        return True, ""
    return False, "dropped"


@register_env("YODO-BatteryStanding-v1", max_episode_steps=2000)
class BatteryStandingEnv(YodoTaskEnv):
    category = "battery"
    task_name = "battery_standing"

    def select_receptacle(self, instance: dict, options: dict):
        return self.receptacles_for(instance, "platform")[0], None

    def object_start_pose(self, xy, yaw) -> np.ndarray:
        return on_its_side(self.episode.instance, xy, yaw)

    def state_verdict(self) -> tuple[bool, str]:
        return battery_standing_verdict(self.object_in_receptacle_frame(),
                                        self.episode.instance, self.episode.receptacle)

    def reward_goal(self) -> RewardGoal:
        """Upright on the platform's top, negative end down."""
        top = self.episode.receptacle["params"]["height_mm"] * MM
        z = np.array([0.0, 0.0, 1.0])
        return RewardGoal(np.array([0.0, 0.0, top + self.episode.instance["extents_m"][2] / 2]),
                          z, z, symmetric=False)
