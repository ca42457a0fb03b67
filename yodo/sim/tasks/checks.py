"""Geometric facts the success checks share: axis tilt and an object's extent in a frame."""

from __future__ import annotations

import math

import numpy as np

TILT_LIMIT_DEG = 10.0


def axis_angle_deg(a, b, *, unsigned: bool = False) -> float:
    """Angle between two directions; unsigned treats a and -a as the same axis. In scalars:
    the gym API's success check asks at every step."""
    a, b = np.asarray(a, float).tolist(), np.asarray(b, float).tolist()
    c = sum(x * y for x, y in zip(a, b)) / (math.hypot(*a) * math.hypot(*b))
    if unsigned:
        c = abs(c)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def box_corners(bounds) -> np.ndarray:
    lo, hi = np.asarray(bounds, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def box_centre(bounds) -> np.ndarray:
    lo, hi = np.asarray(bounds, np.float64)
    return (lo + hi) / 2


def box_lowest(bounds, direction) -> float:
    """The least value of corner . direction over the box's corners: its lowest point along a
    direction, in scalars (the gym API asks at every step)."""
    (lo, hi), d = np.asarray(bounds, float).tolist(), np.asarray(direction, float).tolist()
    return sum(min(d[i] * lo[i], d[i] * hi[i]) for i in range(3))


def corners_in(frame_T_object: np.ndarray, bounds) -> np.ndarray:
    """The object's bounding-box corners expressed in another frame."""
    c = box_corners(bounds)
    return c @ frame_T_object[:3, :3].T + frame_T_object[:3, 3]
