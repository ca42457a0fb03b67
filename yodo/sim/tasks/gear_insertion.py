"""YODO-GearInsertion-v1: put a gear onto its shaft (paper Sec. V-E).

Clearances are the manifest's shafts, chosen by their nominal clearance: 0.1, 0.5 and 5 mm
diametral. Where a bore is too small for 5, the "5 mm" shaft's real clearance is 3 mm (the
manifest's ``clearance_mm``; trial records carry it). Success: the gear is released and its bore has passed over the shaft, i.e. the shaft
runs through the hole: the gear's axis is within 10 degrees of the shaft's, the shaft axis passes
inside the bore, and the bore's lower opening (the lower end of the gear's axis inside the part)
is at least ``PASSED_DEPTH_M`` below the shaft top. A tilted gear's rim may dip lower than that;
it does not count.
"""

from __future__ import annotations

import math

import numpy as np
import sapien
from mani_skill.utils.registration import register_env

from yodo.errors import YodoError
from yodo.sim import contact_groups
from yodo.sim.tasks.base import YodoTaskEnv, yaw_pose
from yodo.sim.tasks.rewards import RewardGoal
from yodo.sim.tasks.checks import TILT_LIMIT_DEG, box_lowest

MM = 1e-3
PASSED_DEPTH_M = 3e-3
DEFAULT_CLEARANCE_MM = 0.1


def shaft_top_m(shaft: dict) -> float:
    p = shaft["params"]
    return (p["base_height_mm"] + p["shaft_length_mm"]) * MM


def gear_verdict(shaft_T_gear: np.ndarray, gear: dict, shaft: dict) -> tuple[bool, str]:
    """Success and failure reason of a gear pose in its shaft's frame (z up the shaft).

    In scalars where it can be: the gym API checks it at every control step."""
    T = np.asarray(shaft_T_gear, np.float64)
    R, t = T[:3, :3], T[:3, 3]
    top = shaft_top_m(shaft)
    bore_r = gear["params"]["bore_diameter_mm"] / 2 * MM
    tilt = math.degrees(math.acos(min(1.0, abs(float(R[2, 2])))))  # gear axis to shaft axis
    bounds = np.asarray(gear["bounds_m"], np.float64)
    lowest = box_lowest(bounds, R[2]) + float(t[2])
    lo_z, hi_z = float(bounds[0, 2]), float(bounds[1, 2])
    bore_bottom = min(R[2, 2] * lo_z, R[2, 2] * hi_z) + t[2]  # the lower end of the bore's axis
    # Where the shaft axis pierces the gear's mid-plane, in the gear's frame: inside the bore?
    mid = (lo_z + hi_z) / 2
    o, d = -R.T @ t, R[2]  # the shaft's origin and axis in the gear's frame
    axis_offset = np.inf if abs(d[2]) < 1e-6 else math.hypot(*(o + d * (mid - o[2]) / d[2])[:2])
    threaded = axis_offset < bore_r
    if threaded and tilt <= TILT_LIMIT_DEG and bore_bottom <= top - PASSED_DEPTH_M:
        return True, ""
    if lowest < shaft["params"]["base_height_mm"] * MM and not threaded:
        return False, "dropped"
    if bore_bottom > top - PASSED_DEPTH_M and math.hypot(t[0], t[1]) < 0.03:
        return False, "stuck_on_top"
    if tilt > TILT_LIMIT_DEG:
        return False, "tilted"
    return False, "dropped"


@register_env("YODO-GearInsertion-v1", max_episode_steps=2000)
class GearInsertionEnv(YodoTaskEnv):
    category = "gear"
    task_name = "gear_insertion"
    # A gear is 50-150 convex parts, and a pad's face spans dozens of teeth: the hull halves the
    # cost of holding one. A battery (a few parts) keeps exact contacts: its hull's cone over
    # the terminal nub would meet a pad's edge where the cell has no material, and in 20
    # oracle episodes of assembly that slid cells in the hand (17 of 20 passed, 20 with exact).
    object_contact_hull = True
    gripper_stiffness = 1000.0  # 21 N on a 42 mm gear: a harder grip lets the thin gears creep

    def select_receptacle(self, instance: dict, options: dict):
        clearance = float(options.get("clearance_mm", DEFAULT_CLEARANCE_MM))
        shafts = self.receptacles_for(instance, "shaft")
        for s in shafts:
            if abs(s["params"]["nominal_clearance_mm"] - clearance) < 1e-9:
                return s, clearance
        known = sorted(s["params"]["nominal_clearance_mm"] for s in shafts)
        raise YodoError(f"no shaft with clearance {clearance} mm for {instance['name']}; "
                        f"its shafts have {', '.join(map(str, known))} mm")

    def object_start_pose(self, xy, yaw) -> np.ndarray:
        return yaw_pose(xy[0], xy[1], -self.episode.instance["bounds_m"][0][2], yaw)

    def _load_task_extras(self, scene) -> None:
        """The shaft's base is a flat support for the gear's hull (yodo.sim.contact_groups): a
        gear resting on it, or lowered to just above it, meets it with one shape instead of
        every part of its underside. The shaft itself meets the exact bore, both at the fit's
        contact offset (``PhysicsConfig.fit_contact_offset_m`` says why)."""
        shaft = self.episode.receptacle
        base_top = shaft["params"]["base_height_mm"] * MM
        body = self.receptacle_actor.find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
        base, shaft_parts = [], []
        for s in body.collision_shapes:
            top = (np.asarray(s.get_vertices())[:, 2] * s.get_scale()[2]).max()
            (base if top <= base_top + 1e-6 else shaft_parts).append(s)
        gear = self.object_actor.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        hull = contact_groups.ROLES["hull"][0]
        bore_parts = [s for s in gear.collision_shapes if s.get_collision_groups()[0] != hull]
        for shape in shaft_parts + bore_parts:
            shape.contact_offset = self.task.cell.physics.fit_contact_offset_m
        if shaft["params"]["base_diameter_mm"] <= 2 * np.max(np.abs(self.episode.instance["bounds_m"])):
            return  # a base narrower than the gear is no plane to it
        contact_groups.assign(base, "support")

    def state_verdict(self) -> tuple[bool, str]:
        return gear_verdict(self.object_in_receptacle_frame(), self.episode.instance,
                            self.episode.receptacle)

    def reward_goal(self) -> RewardGoal:
        """Down the shaft onto its base, either face down."""
        lo, hi = np.asarray(self.episode.instance["bounds_m"])[:, 2]
        base = self.episode.receptacle["params"]["base_height_mm"] * MM
        z = np.array([0.0, 0.0, 1.0])
        return RewardGoal(np.array([0.0, 0.0, base + (hi - lo) / 2]), z, z, symmetric=True)

    def task_state(self) -> dict[str, float]:
        """The shaft's diametral clearance (the nominal one's real value)."""
        return dict(clearance_mm=float(self.episode.receptacle["clearance_mm"]))
