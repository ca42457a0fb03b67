"""Compressed sample shards and their manifest (the format yodo.nunocs.dataset reads).

Each ``shard_NNNNN.npz`` holds S samples stacked along the first axis:
points (S,N,3) camera-frame cloud, nunocs (S,N,3) labels in [0,1], scale (S,3) = extents /
extents[0], camera_T_nunocs (S,4,4), extents (S,3) metres, instance (S,) index into the
manifest's ``instances``, n_valid (S,) object pixels with depth, missing_rate (S,), and
mask_packed (S, ceil(H*W/8)) the object mask as packed bits (np.unpackbits, reshape to H x W).
"""

from __future__ import annotations

import hashlib

import numpy as np

from yodo.io import atomic_write_bytes, npz_bytes

MANIFEST_VERSION = 1


def shard_name(k: int) -> str:
    return f"shard_{k:05d}.npz"


def pack(samples) -> dict[str, np.ndarray]:
    return {
        "points": np.stack([s.points for s in samples]).astype(np.float32),
        "nunocs": np.stack([s.nunocs for s in samples]).astype(np.float32),
        "scale": np.stack([s.scale for s in samples]).astype(np.float32),
        "camera_T_nunocs": np.stack([s.camera_T_nunocs for s in samples]).astype(np.float32),
        "extents": np.stack([s.extents for s in samples]).astype(np.float32),
        "instance": np.asarray([s.instance for s in samples], np.int32),
        "n_valid": np.asarray([s.n_valid for s in samples], np.int32),
        "missing_rate": np.asarray([s.missing_rate for s in samples], np.float32),
        "mask_packed": np.stack([np.packbits(s.mask.ravel()) for s in samples]),
    }


def write_shard(path, arrays: dict[str, np.ndarray]) -> str:
    """Write atomically; return the file's sha256."""
    data = npz_bytes(**arrays)
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()
