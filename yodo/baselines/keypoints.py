"""The category keypoints that kPAM and kPAM 2.0 detect, "annotated" once per category in each
instance's own canonical frame and computed from its CAD geometry (the manifest's bounds).

- battery: ``negative_end`` (the centre of the flat end, z = 0) and ``positive_end`` (the tip of
  the nub, z = top); both oriented along the cell's axis, negative end to nub.
- gear: ``bore_bottom`` and ``bore_top``, the bore's centres on the gear's two outer faces (a
  hub's face counts), oriented along the axis from bottom to top.

A plain gear is the same turned over, so "bottom" cannot be told from the part: its keypoints
are labelled by where the part lies, the lower one ``bore_bottom`` (``ordered``). A hub gear
and every cell have an up; their labels follow the part.
"""

from __future__ import annotations

import numpy as np

KEYPOINTS = {
    "battery": ("negative_end", "positive_end"),
    "gear": ("bore_bottom", "bore_top"),
}


def names(category: str) -> tuple[str, ...]:
    if category not in KEYPOINTS:
        raise KeyError(f"no keypoints for category {category!r}; known: {', '.join(KEYPOINTS)}")
    return KEYPOINTS[category]


def canonical(instance: dict) -> tuple[np.ndarray, np.ndarray]:
    """(points (2, 3), axes (2, 3)) of an instance's keypoints in its own frame, in ``names``
    order: both categories have them on the z axis at the bounds' two ends, axis +z."""
    lo, hi = np.asarray(instance["bounds_m"], np.float64)[:, 2]
    points = np.array([[0.0, 0.0, lo], [0.0, 0.0, hi]])
    axes = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    return points, axes


def flip_symmetric(instance: dict) -> bool:
    return bool(instance.get("symmetry", {}).get("flip", False))


def ordered(instance: dict, world_T_obj: np.ndarray, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """(points (2, 3), axes (2, 3)) in the world frame as they are labelled with the instance
    posed at world_T_obj: a flip-symmetric instance's two keypoints ordered along ``up`` (the
    first the lower), their axes from the first to the second."""
    pts, axes = canonical(instance)
    T = np.asarray(world_T_obj, np.float64)
    world = pts @ T[:3, :3].T + T[:3, 3]
    dirs = axes @ T[:3, :3].T
    if flip_symmetric(instance) and (world[1] - world[0]) @ np.asarray(up, np.float64) < 0:
        world, dirs = world[::-1].copy(), -dirs[::-1]
    return world, dirs
