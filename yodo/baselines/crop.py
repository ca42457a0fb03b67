"""The square image crop around a segmented object that the baselines' networks see (kPAM's
"crop box"), and the mapping between its pixels and the full image's.

Coordinates follow ``yodo.perception.cloud.project`` / ``backproject``: pixel k's centre is at
coordinate k, so pixel k spans [k - 0.5, k + 0.5). A box is (u0, v0, side): the square
[u0, u0 + side) x [v0, v0 + side) in those coordinates, centred on the mask's bounding box and
``margin`` wider than its longer side. A crop samples it at size x size, crop pixel i centred at
u0 + (i + 0.5) side / size, by nearest neighbour (depth and mask must not blend an edge with what
lies behind it); pixels outside the image are 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yodo.errors import YodoError


@dataclass
class Crop:
    gray: np.ndarray  # (S, S) uint8
    depth: np.ndarray  # (S, S) float32 metres, 0 = missing
    mask: np.ndarray  # (S, S) bool: the object's segment
    box: np.ndarray  # (3,) float64: u0, v0, side (full-image pixels)


def crop_box(mask: np.ndarray, margin: float = 0.25, min_side: float = 24.0) -> np.ndarray:
    vs, us = np.nonzero(mask)
    if us.size == 0:
        raise YodoError("the object's mask is empty: nothing to crop")
    side = max(float(max(np.ptp(us), np.ptp(vs)) + 1) * (1.0 + margin), min_side)
    cu, cv = (us.min() + us.max()) / 2.0, (vs.min() + vs.max()) / 2.0
    return np.array([cu - side / 2.0, cv - side / 2.0, side])


def to_image(xy: np.ndarray, box: np.ndarray, size: int) -> np.ndarray:
    """Crop coordinates (..., 2) (x right, y down; crop pixel i centred at i) to full-image
    coordinates (u, v)."""
    return np.asarray(box[:2]) + (np.asarray(xy, np.float64) + 0.5) * (box[2] / size)


def to_crop(uv: np.ndarray, box: np.ndarray, size: int) -> np.ndarray:
    return (np.asarray(uv, np.float64) - np.asarray(box[:2])) * (size / box[2]) - 0.5


def take(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, box: np.ndarray,
         size: int) -> Crop:
    """The crop of a frame's gray, depth and the object's mask within box."""
    H, W = depth.shape
    centres = np.round(to_image(np.c_[np.arange(size), np.arange(size)], box, size)).astype(int)
    u, v = centres[:, 0], centres[:, 1]
    inside = (v[:, None] >= 0) & (v[:, None] < H) & (u[None, :] >= 0) & (u[None, :] < W)
    vv, uu = np.clip(v, 0, H - 1)[:, None], np.clip(u, 0, W - 1)[None, :]
    return Crop(gray=np.where(inside, gray[vv, uu], 0).astype(np.uint8),
                depth=np.where(inside, depth[vv, uu], 0.0).astype(np.float32),
                mask=inside & mask[vv, uu].astype(bool),
                box=np.asarray(box, np.float64))
