"""The keyframe pool's pose graph on synthetic partial views."""

from __future__ import annotations

import numpy as np

from yodo.perception.cloud import estimate_normals, rotation_angle_deg
from yodo.perception.keyframes import KeyframePool


def _disc_views(rng, sides):
    """A gear-like disc (20 mm radius, 8 mm tall: top face and rim), the part of it facing each
    direction in sides, with 0.2 mm noise, in the object frame."""
    n = 3000
    a, rr = rng.uniform(0, 2 * np.pi, n), 0.02 * np.sqrt(rng.uniform(0.1, 1, n))
    b = rng.uniform(0, 2 * np.pi, n)
    pts = np.concatenate([np.stack([rr * np.cos(a), rr * np.sin(a), np.full(n, 0.008)], 1),
                          np.stack([0.02 * np.cos(b), 0.02 * np.sin(b),
                                    rng.uniform(0, 0.008, n)], 1)])
    outward = np.concatenate([np.tile([0.0, 0.0, 1.0], (n, 1)),
                              np.stack([np.cos(b), np.sin(b), np.zeros(n)], 1)])
    for d in sides:
        seen = outward @ d > 0.05
        p = pts[seen] + rng.normal(0, 2e-4, (seen.sum(), 3))
        yield p, estimate_normals(p, 0.004, towards=p.mean(0) + d)


def test_partly_overlapping_views_placed_right_stay_put():
    # Each view holds rim the other does not see; matched to the nearest rim of the other, a
    # least-squares edge turned the second keyframe by ~16 deg.
    rng = np.random.default_rng(0)
    (pa, na), (pb, nb) = _disc_views(rng, [np.array([0.6, 0.0, 0.8]),
                                           np.array([-0.2, 0.6, 0.77])])
    pool = KeyframePool(icp_distance_m=0.003)
    pool.add(0, np.eye(3), pa, na)
    A = pool.add(1, np.eye(3), pb, nb)  # the view rotation only decides which keyframes pair
    assert pool.optimisations == 1
    assert rotation_angle_deg(A[:3, :3]) < 3.0 and np.linalg.norm(A[:3, 3]) < 5e-4
