"""Geometric facts the success checks share: axis tilt and an object's extent in a frame."""

from __future__ import annotations

import numpy as np

TILT_LIMIT_DEG = 10.0


def axis_angle_deg(a, b, *, unsigned: bool = False) -> float:
    """Angle between two directions; unsigned treats a and -a as the same axis."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    if unsigned:
        c = abs(c)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def box_corners(bounds) -> np.ndarray:
    lo, hi = np.asarray(bounds, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def corners_in(frame_T_object: np.ndarray, bounds) -> np.ndarray:
    """The object's bounding-box corners expressed in another frame."""
    c = box_corners(bounds)
    return c @ frame_T_object[:3, :3].T + frame_T_object[:3, 3]
