"""A tiny synthetic NUNOCS data generator, for the tests only.

Gear-like annuli (outer radius R, bore r, height h) with a random pose in front of the camera;
the camera (at the origin, looking down +z) sees the surface points whose normals face it.
Labels follow the datagen contract: u = (p_obj - bbox_center) / extents + 0.5, s = extents / extents[0].
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

SYMMETRY = {"type": "rotation_z", "axis": [0.0, 0.0, 1.0], "step_deg": 5.0, "order": 72}
INSTANCE = "synthetic_annulus"


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return Rotation.random(random_state=rng).as_matrix()


def annulus_surface(rng, R, r, h, n):
    """n points (and outward normals) on an annulus solid centred at the origin, axis z."""
    areas = np.array([2 * np.pi * R * h, 2 * np.pi * r * h, np.pi * (R * R - r * r), np.pi * (R * R - r * r)])
    part = rng.choice(4, size=n, p=areas / areas.sum())
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(-h / 2, h / 2, n)
    rad = np.sqrt(rng.uniform(r * r, R * R, n))
    pts = np.zeros((n, 3))
    nrm = np.zeros((n, 3))
    c, s = np.cos(th), np.sin(th)
    for k, (rr, zz, nn) in enumerate([(R, z, (c, s, 0 * c)), (r, z, (-c, -s, 0 * c)),
                                      (rad, np.full(n, h / 2), (0 * c, 0 * c, 1 + 0 * c)),
                                      (rad, np.full(n, -h / 2), (0 * c, 0 * c, -1 + 0 * c))]):
        m = part == k
        rr = rr[m] if np.ndim(rr) else rr
        pts[m] = np.c_[rr * c[m], rr * s[m], zz[m]]
        nrm[m] = np.c_[nn[0][m], nn[1][m], nn[2][m]]
    return pts, nrm


def add_hub(rng, pts, nrm, r, R, h, hub_h):
    """A hub on the +z face, a ring from the bore out to halfway to the rim, ``hub_h`` high: the
    annulus then has an up. Returns the points, normals and the z of the new box centre."""
    n = len(pts) // 4
    rh = r + 0.5 * (R - r)
    th = rng.uniform(0, 2 * np.pi, n)
    c, s = np.cos(th), np.sin(th)
    side = np.c_[rh * c, rh * s, rng.uniform(h / 2, h / 2 + hub_h, n)]
    rad = np.sqrt(rng.uniform(r * r, rh * rh, n))
    top = np.c_[rad * c, rad * s, np.full(n, h / 2 + hub_h)]
    # the face under the hub is covered now
    keep = ~((np.abs(pts[:, 2] - h / 2) < 1e-12) & (np.hypot(pts[:, 0], pts[:, 1]) < rh))
    pts = np.r_[pts[keep], side, top]
    nrm = np.r_[nrm[keep], np.c_[c, s, 0 * c], np.c_[0 * c, 0 * c, 1 + 0 * c]]
    return pts, nrm, hub_h / 2


def sample(rng: np.random.Generator, n_points: int = 256, *, dims=None, tilt_deg: float = 60.0,
           hub: float = 0.0):
    """One sample dict in the shard format (no mask); ``hub`` > 0: a hub that high (m) on top."""
    if dims is None:
        R = rng.uniform(0.02, 0.05)
        dims = (R, R * rng.uniform(0.2, 0.5), rng.uniform(0.008, 0.03))
    R, r, h = dims
    pts, nrm = annulus_surface(rng, R, r, h, 6 * n_points)
    zc = 0.0
    if hub > 0:
        pts, nrm, zc = add_hub(rng, pts, nrm, r, R, h, hub)
        pts = pts - [0.0, 0.0, zc]  # the object frame is the box centre
    # orientation: spin about z, then tilt the axis towards the camera (objects on a table seen
    # obliquely), so the top face and the outer wall are visible
    spin = rng.uniform(0, 2 * np.pi)
    cs, ss = np.cos(spin), np.sin(spin)
    Rz = np.array([[cs, -ss, 0], [ss, cs, 0], [0, 0, 1]])
    a = np.radians(180 - rng.uniform(0, tilt_deg))  # axis roughly pointing at the camera (-z)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    rot = Rx @ Rz
    t = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.4, 0.6)])
    p_cam = pts @ rot.T + t
    n_cam = nrm @ rot.T
    vis = np.einsum("ij,ij->i", n_cam, p_cam) < 0
    idx = np.nonzero(vis)[0]
    pick = rng.choice(idx, n_points, replace=len(idx) < n_points)
    extents = np.array([2 * R, 2 * R, h + hub])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot, t
    return {"points": p_cam[pick].astype(np.float32),
            "nunocs": np.clip(pts[pick] / extents + 0.5, 0, 1).astype(np.float32),
            "scale": (extents / extents[0]).astype(np.float32),
            "camera_T_nunocs": T.astype(np.float32), "extents": extents.astype(np.float32),
            "instance": 0, "n_valid": len(idx), "missing_rate": 0.0}


def batch(rng, n: int, n_points: int = 256, **kw) -> dict[str, np.ndarray]:
    ss = [sample(rng, n_points, **kw) for _ in range(n)]
    out = {k: np.stack([s[k] for s in ss]) for k in ss[0]}
    out["instance"] = out["instance"].astype(np.int32)
    out["n_valid"] = out["n_valid"].astype(np.int32)
    out["missing_rate"] = out["missing_rate"].astype(np.float32)
    return out


def write_dataset(root: Path, n_samples: int, per_shard: int, n_points: int = 256, seed: int = 0,
                  category: str = "gear", symmetry=SYMMETRY, hub: float = 0.0) -> Path:
    """Shards + manifest in the datagen layout under ``root``, and the assets manifest of their
    instance under ``root / "assets"``; returns root. ``hub`` > 0: annuli with a hub (an up)."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    shards = []
    for k, s0 in enumerate(range(0, n_samples, per_shard)):
        arrays = batch(rng, min(per_shard, n_samples - s0), n_points, hub=hub)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        name = f"shard_{k:05d}.npz"
        (root / name).write_bytes(buf.getvalue())
        shards.append({"file": name, "samples": len(arrays["points"]),
                       "sha256": hashlib.sha256(buf.getvalue()).hexdigest()})
    manifest = {"version": 1, "category": category, "points_per_sample": n_points, "shards": shards,
                "instances": [INSTANCE], "symmetry": symmetry}
    (root / "manifest.json").write_text(json.dumps(manifest))
    write_assets(root / "assets", category, symmetry, flip=hub <= 0)
    return root


def write_assets(root: Path, category: str = "gear", symmetry=SYMMETRY, flip: bool = True) -> Path:
    """The assets manifest of the synthetic annulus (under ``root``, which it returns), whose
    ``symmetry.flip`` training and evaluation read; an annulus is flip-symmetric."""
    root.mkdir(parents=True, exist_ok=True)
    manifest = {"version": 1, "category": category,
                "instances": [{"name": INSTANCE, "split": "train", "symmetry": {**symmetry, "flip": flip}}]}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root
