"""DON's training correspondences between two crops of the scanning data (``baseline_data``).

- **Same scene** (two views of one placement): a pixel's depth lifts it to a world point, the
  other view's known pose projects it; it is a match where it lands inside the other crop on the
  object on a pixel that sees a point within ``match_gap_m`` of it (seen, not hidden).
- **Across instances** (two training instances of the category): matched through their shared
  canonical frame, not through keypoints. A point's canonical coordinates are its place in its
  instance's own frame, scaled by the instance's size: height along the axis as a fraction of
  the length, and across the axis in units of the radius. A plain gear is the same turned over;
  its frame is turned so that its axis points up, as its keypoints are labelled. A pixel's match
  is the other crop's pixel nearest in those coordinates, within ``cross_match_tol``.
- **Non-matches:** random object pixels of the other crop farther than ``nonmatch_min_dist`` in
  canonical coordinates.
- **Symmetry.** Both categories are solids of revolution about their axis (``rotation_z``):
  nothing in an image tells one azimuth about the axis from another. Coordinates that keep the
  azimuth made points that look alike non-matches, within a scene and across, and the net learnt
  nothing that told a cell's two ends apart (44 % of cross-instance matches of a keypoint on
  training views landed on the other end). So for such an instance the coordinates are the
  distance from the axis and the height alone (``canonical(..., symmetric=True)``).

Pixels are flat indices into a crop (row-major, S x S). A crop pixel's depth is its full-image
pixel's, ``round(to_image(...))`` (``yodo.baselines.crop``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from yodo.baselines.crop import to_crop, to_image
from yodo.baselines.crop_net import lift


def crop_pixels(box: np.ndarray, size: int) -> np.ndarray:
    """(S*S, 2) the full-image pixel (u, v) that each crop pixel samples."""
    ij = np.arange(size)
    centres = np.round(to_image(np.c_[ij, ij], box, size))
    u, v = np.meshgrid(centres[:, 0], centres[:, 1])
    return np.c_[u.ravel(), v.ravel()]


def crop_points_camera(depth: np.ndarray, box: np.ndarray, K) -> np.ndarray:
    """(S*S, 3) each crop pixel's point in the camera frame (z = 0 where depth is missing)."""
    return lift(crop_pixels(box, depth.shape[0]), depth.ravel(), K)


def to_world(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:3, :3].T + T[:3, 3]


def reprojection_matches(world_a: np.ndarray, valid_a: np.ndarray, world_b: np.ndarray, valid_b: np.ndarray,
                         box_b: np.ndarray, world_T_camera_b: np.ndarray, K, n: int,
                         rng: np.random.Generator, max_gap_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(idx_a, idx_b): up to n matches from crop a's valid pixels into crop b (world points
    world_a, world_b), by reprojection: the pixel of b that a's point projects into, if it sees a
    point within max_gap_m of it (so a's point is seen there, not hidden behind the object, and
    not smeared across a grazing pixel). Empty arrays where none is seen in b."""
    cand = np.flatnonzero(valid_a)
    if cand.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    cand = rng.permutation(cand)[: 4 * n]
    cam = to_world(np.linalg.inv(world_T_camera_b), world_a[cand])
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.c_[K.fx * cam[:, 0] / z + K.cx, K.fy * cam[:, 1] / z + K.cy]
    S = int(round(np.sqrt(len(world_b))))
    xy = np.rint(to_crop(uv, box_b, S))
    ok = (z > 0) & np.isfinite(xy).all(1) & (xy >= 0).all(1) & (xy < S).all(1)
    xy = np.where(ok[:, None], xy, 0).astype(int)
    ib = xy[:, 1] * S + xy[:, 0]
    ok &= valid_b[ib] & (np.linalg.norm(world_b[ib] - world_a[cand], axis=1) < max_gap_m)
    return cand[ok][:n], ib[ok][:n]


def canonical(points_world: np.ndarray, world_T_object: np.ndarray, bounds: np.ndarray,
              flip_symmetric: bool, camera_world: np.ndarray | None = None,
              symmetric: bool = False) -> np.ndarray:
    """(N, 3) canonical coordinates (module docstring): x, y across the axis (the azimuth from
    the camera's side when ``camera_world``, the camera centre, is given), z along it; for a
    ``symmetric`` instance (a solid of revolution) the distance from the axis, 0, z."""
    T = np.asarray(world_T_object, np.float64)
    if flip_symmetric and T[2, 2] < 0:  # the instance's z points down: turn it over about x
        T = T @ np.diag([1.0, -1.0, -1.0, 1.0])
        lo, hi = np.asarray(bounds, np.float64)
        bounds = np.array([[lo[0], -hi[1], -hi[2]], [hi[0], -lo[1], -lo[2]]])
    lo, hi = np.asarray(bounds, np.float64)
    centre = (lo + hi) / 2
    radius = max(float(hi[0] - lo[0]), float(hi[1] - lo[1])) / 2
    Tinv = np.linalg.inv(T)
    p = to_world(Tinv, np.asarray(points_world, np.float64)) - centre
    xy = p[:, :2] / radius
    if symmetric:
        xy = np.c_[np.linalg.norm(xy, axis=1), np.zeros(len(xy))]
    elif camera_world is not None:
        c = to_world(Tinv, np.asarray(camera_world, np.float64)[None])[0] - centre
        a = -np.arctan2(c[1], c[0])
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        xy = xy @ R.T
    z = (p[:, 2] + centre[2] - lo[2]) / (hi[2] - lo[2])
    return np.c_[xy, z]


def canonical_matches(canon_a: np.ndarray, valid_a: np.ndarray, canon_b: np.ndarray, valid_b: np.ndarray,
                      n: int, rng: np.random.Generator, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(idx_a, idx_b): up to n of a's valid pixels and b's valid pixel nearest in canonical
    coordinates, within tol."""
    ia, ib_all = np.flatnonzero(valid_a), np.flatnonzero(valid_b)
    if ia.size == 0 or ib_all.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    ia = rng.permutation(ia)[: 2 * n]
    dist, j = cKDTree(canon_b[ib_all]).query(canon_a[ia])
    ok = dist < tol
    return ia[ok][:n], ib_all[j[ok]][:n]


def nonmatches(canon_a: np.ndarray, idx_a: np.ndarray, canon_b: np.ndarray, valid_b: np.ndarray,
               per_match: int, rng: np.random.Generator, min_dist: float) -> tuple[np.ndarray, np.ndarray]:
    """(idx_a, idx_b): for each of a's matched pixels, per_match random object pixels of b
    farther than min_dist from it in canonical coordinates."""
    vb = np.flatnonzero(valid_b)
    if vb.size == 0 or idx_a.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    a = np.repeat(idx_a, per_match)
    b = vb[rng.integers(0, vb.size, a.size)]
    far = np.linalg.norm(canon_a[a] - canon_b[b], axis=1) > min_dist
    return a[far], b[far]
