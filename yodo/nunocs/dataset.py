"""Lazy, validated reader of the datagen shards, and a deterministic batch iterator.

Layout (written by rule 'datagen'): ``<data_dir>/manifest.json`` and ``<data_dir>/shard_NNNNN.npz``.
The manifest lists each shard's file, sample count and sha256, the points per sample and the
category's symmetry. Shards are opened only when a batch needs them (an LRU cache of
``cache_shards`` decoded shards); the first load checks the sha256, the arrays' names, shapes,
dtypes and finiteness, and the label range. Anything wrong -> ArtifactError naming the file and
"rerun rule 'datagen'".
"""

from __future__ import annotations

import hashlib
import zipfile
from collections import OrderedDict
from pathlib import Path
from typing import Iterator

import numpy as np

from yodo.errors import ArtifactError
from yodo.io import read_json

RULE = "datagen"
# name -> trailing shape (after the sample axis); "N" is points_per_sample
ARRAYS: dict[str, tuple] = {
    "points": ("N", 3),
    "nunocs": ("N", 3),
    "scale": (3,),
    "camera_T_nunocs": (4, 4),
    "extents": (3,),
    "instance": (),
    "n_valid": (),
    "missing_rate": (),
}
LOADED = ("points", "nunocs", "scale", "camera_T_nunocs", "extents", "instance")
LABEL_TOL = 1e-3


def _corrupt(path: Path, why: str) -> ArtifactError:
    return ArtifactError(f"corrupt shard {path}: {why} (rerun rule '{RULE}')")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class NunocsDataset:
    """The first ``num_samples`` samples (0 = all) of a datagen output, in shard order."""

    def __init__(self, data_dir: str | Path, num_samples: int = 0, *, verify_sha256: bool = True,
                 cache_shards: int = 64):
        self.data_dir = Path(data_dir)
        mpath = self.data_dir / "manifest.json"
        m = read_json(mpath, produced_by=RULE)
        self.manifest = m

        def bad(why: str) -> ArtifactError:
            return ArtifactError(f"corrupt artifact {mpath}: {why} (rerun rule '{RULE}')")

        if not isinstance(m, dict) or m.get("version") != 1:
            raise bad(f"expected version 1, got {m.get('version') if isinstance(m, dict) else type(m).__name__}")
        try:
            self.points_per_sample = int(m["points_per_sample"])
            shards = list(m["shards"])
            self.entries = [(str(s["file"]), int(s["samples"]), s.get("sha256")) for s in shards]
        except (KeyError, TypeError, ValueError) as e:
            raise bad(f"missing or malformed field {e}") from e
        if self.points_per_sample < 1 or not self.entries or any(n < 0 for _, n, _ in self.entries):
            raise bad("needs points_per_sample >= 1 and a non-empty shard list")
        self.category = m.get("category")
        self.symmetry = m.get("symmetry") or {"type": "none"}
        self.instances = list(m.get("instances", []))
        for name, _, _ in self.entries:
            if not (self.data_dir / name).is_file():
                raise ArtifactError(f"missing shard {self.data_dir / name} listed in {mpath} (rerun rule '{RULE}')")
        counts = np.array([n for _, n, _ in self.entries], dtype=np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(counts)])
        self.available = int(self.offsets[-1])
        self.size = self.available if num_samples <= 0 else min(num_samples, self.available)
        self.requested = num_samples
        self.verify_sha256 = verify_sha256
        self.cache_shards = max(1, cache_shards)
        self._cache: OrderedDict[int, dict[str, np.ndarray]] = OrderedDict()
        self._verified: set[int] = set()

    def __len__(self) -> int:
        return self.size

    # -- shards ------------------------------------------------------------------------------
    def shard_of(self, ids: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.offsets, ids, side="right") - 1

    def load_shard(self, i: int) -> dict[str, np.ndarray]:
        if i in self._cache:
            self._cache.move_to_end(i)
            return self._cache[i]
        name, count, sha = self.entries[i]
        path = self.data_dir / name
        if not path.is_file():
            raise ArtifactError(f"missing shard {path} (rerun rule '{RULE}')")
        if self.verify_sha256 and sha and i not in self._verified:
            got = sha256_file(path)
            if got != sha:
                raise _corrupt(path, f"sha256 {got[:12]}... does not match the manifest's {str(sha)[:12]}...")
            self._verified.add(i)
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in ARRAYS if k not in z.files]
                if missing:
                    raise _corrupt(path, f"missing arrays {missing}")
                arrays = {k: z[k] for k in ARRAYS}
        except ArtifactError:
            raise
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as e:
            raise _corrupt(path, f"{type(e).__name__}: {e}") from e
        self._check(path, arrays, count)
        out = {k: arrays[k] for k in LOADED}
        out["points"] = out["points"].astype(np.float32, copy=False)
        out["nunocs"] = out["nunocs"].astype(np.float32, copy=False)
        self._cache[i] = out
        while len(self._cache) > self.cache_shards:
            self._cache.popitem(last=False)
        return out

    def _check(self, path: Path, a: dict[str, np.ndarray], count: int) -> None:
        n = self.points_per_sample
        for k, trail in ARRAYS.items():
            want = (count, *[n if d == "N" else d for d in trail])
            if a[k].shape != want:
                raise _corrupt(path, f"array '{k}' has shape {a[k].shape}, expected {want}")
            if not (np.issubdtype(a[k].dtype, np.floating) or np.issubdtype(a[k].dtype, np.integer)):
                raise _corrupt(path, f"array '{k}' has dtype {a[k].dtype}")
        for k in ("points", "nunocs", "scale", "camera_T_nunocs", "extents"):
            if not np.isfinite(a[k]).all():
                raise _corrupt(path, f"array '{k}' has non-finite values")
        lab = a["nunocs"]
        if lab.size and (lab.min() < -LABEL_TOL or lab.max() > 1 + LABEL_TOL):
            raise _corrupt(path, f"NUNOCS labels outside [0, 1]: [{lab.min():.4f}, {lab.max():.4f}]")
        if count and (np.abs(a["scale"][:, 0] - 1.0).max() > 1e-3 or (a["scale"] <= 0).any()):
            raise _corrupt(path, "scale must be positive with s[0] == 1")

    # -- access ------------------------------------------------------------------------------
    def get(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Samples by global id (any order): arrays stacked in that order."""
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= self.size):
            raise IndexError(f"sample ids must be in [0, {self.size})")
        shard = self.shard_of(ids)
        out = {k: None for k in LOADED}
        parts = {k: [] for k in LOADED}
        order = []
        for i in np.unique(shard):
            sel = np.nonzero(shard == i)[0]
            arr = self.load_shard(int(i))
            local = ids[sel] - self.offsets[i]
            for k in LOADED:
                parts[k].append(arr[k][local])
            order.append(sel)
        if not order:
            return {k: np.zeros((0,)) for k in LOADED}
        inv = np.argsort(np.concatenate(order), kind="stable")
        for k in LOADED:
            out[k] = np.concatenate(parts[k])[inv]
        return out

    def instance_of(self, ids: np.ndarray) -> np.ndarray:
        """The instance index of each sample id, without stacking the clouds."""
        ids = np.asarray(ids, dtype=np.int64)
        shard = self.shard_of(ids)
        out = np.zeros(len(ids), dtype=np.int64)
        for i in np.unique(shard):
            sel = shard == i
            out[sel] = self.load_shard(int(i))["instance"][ids[sel] - self.offsets[i]]
        return out

    def split(self, val_fraction: float) -> tuple[np.ndarray, np.ndarray]:
        """(train ids, val ids): the last ``val_fraction`` of the used samples are held out."""
        n_val = int(round(self.size * val_fraction)) if self.size > 1 else 0
        n_val = min(n_val, self.size - 1)
        return np.arange(self.size - n_val), np.arange(self.size - n_val, self.size)

    def iter_batches(self, ids: np.ndarray, batch_size: int, rng: np.random.Generator | None,
                     points: int, *, window: int = 64, min_batch: int = 1) -> Iterator[dict[str, np.ndarray]]:
        """Batches of ``ids``; with ``rng`` a shard-windowed shuffle (``window`` shards mixed at a
        time, shard order random) and random point subsets, else in order with a fixed subset.

        Each cloud is cut to ``points`` points: a random subset without replacement when the shard
        has enough, else drawn with replacement. Batches smaller than ``min_batch`` are dropped.
        """
        ids = np.asarray(ids, dtype=np.int64)
        shard = self.shard_of(ids)
        shards = np.unique(shard)
        if rng is not None:
            shards = rng.permutation(shards)
        point_rng = rng if rng is not None else np.random.default_rng(0)
        window = max(1, window)
        carry = np.zeros(0, dtype=np.int64)  # a window's incomplete last batch joins the next window
        for w0 in range(0, len(shards), window):
            chunk = ids[np.isin(shard, shards[w0:w0 + window])]
            if rng is not None:
                chunk = rng.permutation(chunk)
            chunk = np.concatenate([carry, chunk])
            last = w0 + window >= len(shards)
            n_full = len(chunk) if last else len(chunk) // batch_size * batch_size
            carry = chunk[n_full:]
            for b0 in range(0, n_full, batch_size):
                sel = chunk[b0:min(b0 + batch_size, n_full)]
                if len(sel) < min_batch:
                    continue
                batch = self.get(sel)
                batch["ids"] = sel
                yield subsample_points(batch, points, point_rng)


def subsample_points(batch: dict[str, np.ndarray], points: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    b, n = batch["points"].shape[:2]
    if n == points:
        return batch
    if n > points:
        idx = np.argsort(rng.random((b, n)), axis=1)[:, :points]
    else:
        idx = rng.integers(0, n, size=(b, points))
    out = dict(batch)
    out["points"] = np.take_along_axis(batch["points"], idx[..., None], axis=1)
    out["nunocs"] = np.take_along_axis(batch["nunocs"], idx[..., None], axis=1)
    return out
