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

import numpy as np
from mani_skill.utils.registration import register_env
from scipy.spatial import ConvexHull

from yodo.assets.gear import GearParams, rim_inner_radius_mm, root_radius_mm
from yodo.errors import YodoError
from yodo.sim.tasks.base import YodoTaskEnv, yaw_pose
from yodo.sim.tasks.checks import TILT_LIMIT_DEG, axis_angle_deg, corners_in

MM = 1e-3
PASSED_DEPTH_M = 3e-3
DEFAULT_CLEARANCE_MM = 0.1
MAX_TOOTH_GROUP_SPAN_RAD = np.radians(30.0)
MIN_TEETH_TO_MERGE = 30


def shaft_top_m(shaft: dict) -> float:
    p = shaft["params"]
    return (p["base_height_mm"] + p["shaft_length_mm"]) * MM


def gear_verdict(shaft_T_gear: np.ndarray, gear: dict, shaft: dict) -> tuple[bool, str]:
    """Success and failure reason of a gear pose in its shaft's frame (z up the shaft)."""
    top = shaft_top_m(shaft)
    bore_r = gear["params"]["bore_diameter_mm"] / 2 * MM
    tilt = axis_angle_deg(shaft_T_gear[:3, 2], [0, 0, 1], unsigned=True)
    lowest = float(corners_in(shaft_T_gear, gear["bounds_m"])[:, 2].min())
    lo_z, hi_z = np.asarray(gear["bounds_m"])[:, 2]
    bore_ends = shaft_T_gear[:3, :3] @ np.array([[0, 0, lo_z], [0, 0, hi_z]]).T
    bore_bottom = float((bore_ends[2] + shaft_T_gear[2, 3]).min())
    # Where the shaft axis pierces the gear's mid-plane, in the gear's frame: inside the bore?
    gear_T_shaft = np.linalg.inv(shaft_T_gear)
    mid = np.mean(np.asarray(gear["bounds_m"])[:, 2])
    o, d = gear_T_shaft[:3, 3], gear_T_shaft[:3, 2]
    axis_offset = np.inf if abs(d[2]) < 1e-6 else float(np.linalg.norm((o + d * (mid - o[2]) / d[2])[:2]))
    threaded = axis_offset < bore_r
    if threaded and tilt <= TILT_LIMIT_DEG and bore_bottom <= top - PASSED_DEPTH_M:
        return True, ""
    if lowest < shaft["params"]["base_height_mm"] * MM and not threaded:
        return False, "dropped"
    if bore_bottom > top - PASSED_DEPTH_M and np.linalg.norm(shaft_T_gear[:2, 3]) < 0.03:
        return False, "stuck_on_top"
    if tilt > TILT_LIMIT_DEG:
        return False, "tilted"
    return False, "dropped"


def merged_teeth(parts: list[np.ndarray], params: dict) -> list[np.ndarray]:
    """A gear's convex parts with its teeth (the parts wholly outside the root circle) merged
    into hulls of neighbouring teeth.

    Only the fingers, the table and the shaft's base ever touch the teeth, all flat and wider
    than a tooth gap, so a hull over a few tips meets them where the tips do. Every shape pair
    whose bounds overlap costs narrow-phase time each step, touching or not: a pad near six to
    ten separate teeth made holding a gear cost several times the arm's own stepping. The bore
    wedges, which carry the shaft clearance, stay exact. A hull spanning an angle a about the
    axis has a chord across the root circle that dips r_root (1 - cos(a / 2)) below it; a hull
    spans at most the angle where that is one module, half the depth of the rim under the teeth,
    and at most 30 degrees. Gears with fewer than ``MIN_TEETH_TO_MERGE`` teeth keep them exact:
    there a pad spans only two or three teeth, the few hulls there are to save buy little, and
    the hulls changed how a gear settled in the hand: gear2 (24 teeth) or gear3 (18) then jammed
    on its 0.1 mm shaft in one of 20 oracle episodes that pass with exact teeth.
    """
    gear = GearParams(**params)
    if gear.teeth < MIN_TEETH_TO_MERGE:
        return list(parts)
    root_m = root_radius_mm(gear) * MM
    max_span = min(2 * np.arccos(1 - gear.module_mm * MM / root_m), MAX_TOOTH_GROUP_SPAN_RAD)
    radius = [float(np.linalg.norm(p[:, :2], axis=1).min()) for p in parts]
    teeth = [p for p, r in zip(parts, radius) if r >= root_m - 1e-6]
    rest = [p for p, r in zip(parts, radius) if r < root_m - 1e-6]
    angle = np.array([np.arctan2(p[:, 1].mean(), p[:, 0].mean()) for p in teeth])
    # Centre to centre at most one pitch short of the span: a hull then spans about max_span.
    reach = max_span - 2 * np.pi / gear.teeth
    groups, start = [], None
    for i in np.argsort(angle):
        if start is None or angle[i] - angle[start] > reach:
            groups.append([])
            start = i
        groups[-1].append(teeth[i])
    hulls = [g[ConvexHull(g).vertices] for g in map(np.concatenate, groups)]
    rim_m = rim_inner_radius_mm(gear) * MM
    if any(np.linalg.norm(h[:, :2], axis=1).min() < rim_m for h in hulls):
        raise YodoError(f"merging the teeth of a {gear.teeth}-tooth gear reached inside its rim")
    return rest + hulls


@register_env("YODO-GearInsertion-v1", max_episode_steps=2000)
class GearInsertionEnv(YodoTaskEnv):
    category = "gear"
    task_name = "gear_insertion"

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

    def object_collision_parts(self, instance: dict):
        return lambda parts: merged_teeth(parts, instance["params"])

    def state_verdict(self) -> tuple[bool, str]:
        return gear_verdict(self.object_in_receptacle_frame(), self.episode.instance,
                            self.episode.receptacle)
