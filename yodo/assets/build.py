"""Build a category's instances and receptacles into ``<out_dir>/manifest.json`` plus meshes.

Layout (paths in the manifest are relative to its folder):
    <instance>/mesh.obj             watertight render / ray-cast mesh
    <instance>/collision/NNN.obj    convex parts whose union is the same solid
    receptacles/<name>/...          the same for each receptacle
The directory is built beside ``out_dir`` and renamed into place whole: if it exists, the build is
complete.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import shapely
import trimesh
from rich.console import Console
from rich.progress import Progress

from yodo.assets import categories
from yodo.assets.config import AssetsConfig
from yodo.assets.symmetry import instance_symmetry
from yodo.errors import ConfigError
from yodo.geometry.solid import convex_parts, prism_mesh, render_mesh
from yodo.io import atomic_write_json, atomic_write_text, staged_directory

MANIFEST_VERSION = 1
OBJ_DIGITS = 10  # 0.1 nm in metres: far below the 1e-6 m clearance tolerance


def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    atomic_write_text(path, trimesh.exchange.obj.export_obj(mesh, digits=OBJ_DIGITS, include_normals=False,
                                                            include_texture=False, header=None))


def _write_solid(root: Path, rel: str, slabs) -> tuple[dict, list[np.ndarray]]:
    mesh = render_mesh(slabs)
    if not mesh.is_watertight:
        raise RuntimeError(f"render mesh of {rel} is not watertight")
    _write_obj(root / rel / "mesh.obj", mesh)
    parts = convex_parts(slabs)
    part_files = []
    for i, verts in enumerate(parts):
        f = f"{rel}/collision/{i:03d}.obj"
        _write_obj(root / f, prism_mesh(verts))
        part_files.append(f)
    return {"mesh": f"{rel}/mesh.obj", "collision": part_files,
            "extents_m": [float(x) for x in mesh.extents], "bounds_m": mesh.bounds.tolist(),
            "volume_m3": float(mesh.volume), "triangles": int(len(mesh.faces))}, parts


def bore_radius_from_parts(parts: list[np.ndarray]) -> float:
    """Radius of the largest z-axis-centred circle clear of every part (the free bore)."""
    origin = shapely.Point(0.0, 0.0)
    return min(shapely.MultiPoint(v[:, :2]).convex_hull.distance(origin) for v in parts)


def shaft_radius_from_parts(parts: list[np.ndarray], z_above: float) -> float:
    """Largest radial extent of the parts that lie above ``z_above`` (the shaft, not its base)."""
    return max(float(np.linalg.norm(v[:, :2], axis=1).max()) for v in parts if v[:, 2].min() >= z_above - 1e-12)


def instance_specs(cfg: AssetsConfig, cat) -> list[tuple[str, str, object]]:
    if cfg.custom:
        p = getattr(cfg, cat.name)
        return [(f"custom_{cat.name}", "train", p)]
    out, seen = [], set()
    for split in ("train", "test"):
        for i, entry in enumerate(getattr(cfg.category, split)):
            key = f"category.{split}[{i}]"
            if not isinstance(entry, dict) or "name" not in entry:
                raise ConfigError(key, "each instance needs a 'name' and its parameters")
            spec = dict(entry)
            name = str(spec.pop("name"))
            if name in seen:
                raise ConfigError(f"{key}.name", f"duplicate instance name '{name}'")
            seen.add(name)
            out.append((name, split, categories.params_from_dict(cat, spec, key)))
    rng = np.random.default_rng(cfg.category.generator.seed)
    for i in range(cfg.category.generator.count):
        out.append((f"{cat.name}_gen{cfg.category.generator.seed:03d}_{i:03d}", "train", cat.sample(rng)))
    return out


def build(cfg: AssetsConfig) -> dict:
    with staged_directory(cfg.out_dir) as root:
        return _build(cfg, root)


def _build(cfg: AssetsConfig, root: Path) -> dict:
    cat = categories.get(cfg.category.name)
    t0 = time.perf_counter()
    items = instance_specs(cfg, cat)
    instances, receptacles = [], []
    with Progress(console=Console(stderr=True), transient=True) as progress:
        task = progress.add_task(f"assets {cat.name}", total=len(items))
        for name, split, params in items:
            slabs = cat.slabs(params)
            entry = {"name": name, "split": split, "params": asdict(params)}
            solid, obj_parts = _write_solid(root, name, slabs)
            entry.update(solid)
            entry["symmetry"] = instance_symmetry(cfg.category.symmetry_step_deg, slabs)
            instances.append(entry)
            for spec in cat.receptacles(name, params, cfg.receptacles):
                rentry = {"name": spec.name, "kind": spec.kind, "for_instance": name, "params": spec.params}
                solid, parts = _write_solid(root, f"receptacles/{spec.name}", spec.slabs)
                rentry.update(solid)
                if spec.kind == "shaft":
                    base_top = spec.params["base_height_mm"] * 1e-3
                    gap = bore_radius_from_parts(obj_parts) - shaft_radius_from_parts(parts, base_top)
                    rentry["clearance_mm"] = 2.0 * gap * 1e3
                receptacles.append(rentry)
            progress.advance(task)
    train = {i["name"] for i in instances if i["split"] == "train"}
    test = {i["name"] for i in instances if i["split"] == "test"}
    if train & test:
        raise ConfigError("category", f"train and test splits share instances: {sorted(train & test)}")
    manifest = {
        "version": MANIFEST_VERSION,
        "category": cat.name,
        "units": "m",
        "counts": {"train": len(train), "test": len(test), "receptacles": len(receptacles)},
        "instances": instances,
        "receptacles": receptacles,
    }
    manifest["content_sha256"] = hashlib.sha256(repr(manifest).encode()).hexdigest()
    atomic_write_json(root / "manifest.json", manifest)
    manifest["_build_seconds"] = time.perf_counter() - t0
    return manifest


def run_stage(cfg: AssetsConfig) -> None:
    import logging

    manifest = build(cfg)
    logging.getLogger("yodo.assets").info(
        "%s: %d train, %d test, %d receptacles in %.1f s -> %s/manifest.json", manifest["category"],
        manifest["counts"]["train"], manifest["counts"]["test"], manifest["counts"]["receptacles"],
        manifest["_build_seconds"], cfg.out_dir)
