"""Task-relevant grasps (paper Sec. IV-E): proposed in the object's frame from its box, so that
the grasp leaves free what the task needs (a gear held by its rim leaves the bore free; a cell
held across its middle can be stood up or laid in a tray). One module for everyone: the oracle
passes the true pose and the instance's box, a policy its estimate (NUNOCS's category frame and
box); each checks the candidates against its own scene and IK.

Candidates are world_T_tcp poses, fingers across the object's middle (a gear's rim, a cell's
diameter), the TCP as low as the fingertips allow. To stand a cell up the hand must end with
the cell's axis vertical; from a top-down grasp that means a horizontal gripper, whose wrist
then hits the table. So the standing task grasps with the gripper tilted by ``STANDING_TILT``
about its closing axis (the pads stay on the cell's sides) and ends tilted the other way; then
the grasps tilted by ``STANDING_TILT_FALLBACKS``, the wrist nearer above the cell and the hand
ending tilted further the other way. For the tray, grasps tilted by ``TRAY_TILT_FALLBACK``
follow the upright one.
"""

from __future__ import annotations

import numpy as np

from yodo.planning.motion import pose, rot

MM = 1e-3
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # TCP z pointing down, fingers closing along world y
STANDING_TILT = np.radians(45.0)
# Where neither 45 degree grasp can be reached: a cell whose axis points at a wall beside it
# puts the wrist into the wall, and the other tilt out of reach. A cell goes down on its
# negative end, so which way the hand turns it is fixed: one whose negative end points away
# from the base needs the hand leaning away from the base at the grasp, reachable only nearly
# upright (it ends nearly level above the platform).
STANDING_TILT_FALLBACKS = np.radians([30.0, 20.0, 10.0])
# A tray near the base whose spring end faces the base: the cell goes in tilted nub end up, which
# leans the wrist towards the base and folds the elbow past its limit. A grasp tilted about the
# closing axis leans the wrist back out (it ends levelled as it began, so the fingertips still
# clear the rims: the grasp's height allows for the tilt).
TRAY_TILT_FALLBACK = np.radians(10.0)


def grasp_poses(task: str, world_T_obj: np.ndarray, bounds, spec, *,
                tray: dict | None = None) -> list[np.ndarray]:
    """Candidate world_T_tcp grasps, in the order to try them.

    world_T_obj and bounds ((2, 3) box in that frame): the object's frame, z along its axis
    (towards a cell's nub). spec: the gripper (``GripperSpec``). tray: the tray's manifest
    parameters (battery assembly: the grasp's height clears its walls)."""
    lo, hi = np.asarray(bounds, np.float64)
    ext = hi - lo
    middle = (lo + hi) / 2
    if task == "battery_assembly":
        # Towards the nub end by more than half a finger width: with the nub end tilted up,
        # the fingers then rise faster than their lower corners dip towards the walls. On a
        # short cell, no further than keeps the pads on it: a cell held by its end pivots
        # in the grip on the way.
        middle[2] += min(spec.finger_size_m[0] / 2 + 2 * MM, (ext[2] - spec.finger_size_m[0]) / 2)
    centre = world_T_obj[:3, :3] @ middle + world_T_obj[:3, 3]
    if task == "gear_insertion":
        yaw = 0.0
    else:
        axis = world_T_obj[:3, 2]
        yaw = float(np.arctan2(axis[1], axis[0]))  # fingers close across the cell's axis
    if task == "battery_standing":
        tilts = [STANDING_TILT, -STANDING_TILT]
        tilts += [s * t for t in STANDING_TILT_FALLBACKS for s in (1, -1)]
    elif task == "battery_assembly":
        tilts = [0.0, TRAY_TILT_FALLBACK, -TRAY_TILT_FALLBACK]
    else:
        tilts = [0.0]
    # The fingers are symmetric: the same grasp with the wrist turned by a half turn about
    # the approach is another arm configuration (a cell beside the wall needs it).
    yaws = [yaw, yaw + np.pi] if task == "battery_standing" else [yaw]
    out = []
    for tilt, hand_yaw in ((t, y) for t in tilts for y in yaws):
        # Lowest fingertip corner above the table by 1.5 mm.
        reach = (spec.pad_height_m / 2 * np.cos(tilt)
                 + spec.finger_size_m[0] / 2 * abs(np.sin(tilt)))
        R = rot("z", hand_yaw) @ TOOL_DOWN @ rot("y", tilt)
        height = max(centre[2], reach + 1.5 * MM)
        if task == "battery_assembly":
            # Once the cell lies in the tray the fingertips clear its walls by as much as
            # still lets the pads reach the cell's equator (walls are 0.4 d, the axis 0.5 d).
            r = ext[0] / 2
            wall = tray["wall_height_mm"] * MM
            clear = float(np.clip(r - wall - 0.5 * MM, 0.5 * MM, 1.5 * MM))
            height = centre[2] - r + wall + clear + reach
        out.append(pose(R, [centre[0], centre[1], height]))
    return out
