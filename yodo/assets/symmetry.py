"""An instance's symmetry group, as the assets manifest records it, and the readers of that record.

Each manifest instance carries

    "symmetry": {"type": "rotation_z", "axis": [0, 0, 1], "step_deg": 5.0, "order": 72, "flip": bool}

The rotations about the object's z axis are the category's (the paper's 5 degree steps); they are
the same for every instance. ``flip`` is the instance's own, read off its geometry: whether a half
turn about an in-plane axis through the box centre, composed with those rotations, maps it onto
itself (a plain gear: yes; a gear with a hub on one face, or a cell with its terminal nub: no).
It was added to the record after version 1 shipped; readers of the rotations ignore it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from yodo.errors import ArtifactError
from yodo.geometry.solid import Slab, flip_symmetric
from yodo.io import read_json

ROTATION_KEYS = ("type", "axis", "step_deg", "order")


def instance_symmetry(step_deg: float, slabs: list[Slab]) -> dict:
    order = int(round(360.0 / step_deg))
    return {"type": "rotation_z", "axis": [0.0, 0.0, 1.0], "step_deg": step_deg, "order": order,
            "flip": flip_symmetric(slabs, np.radians(step_deg) * np.arange(order))}


def rotation_group(manifest: dict, source: str | Path = "assets manifest") -> dict:
    """The z rotations every instance of an assets manifest shares (the record without ``flip``)."""
    groups = [{k: i["symmetry"][k] for k in ROTATION_KEYS} for i in manifest["instances"]]
    if not groups or any(g != groups[0] for g in groups):
        raise ArtifactError(f"{source}: instances disagree on their rotations about z (rerun rule 'assets')")
    return groups[0]


def load_flips(assets_dir: str | Path, names: list[str]) -> np.ndarray:
    """(len(names),) bool: whether each named instance of ``<assets_dir>/manifest.json`` is
    flip-symmetric. An instance the manifest lacks, or a manifest made before flips were recorded,
    is an ArtifactError saying which rule to rerun."""
    path = Path(assets_dir) / "manifest.json"
    by_name = {i["name"]: i for i in read_json(path, produced_by="assets")["instances"]}
    out = []
    for name in names:
        if name not in by_name:
            raise ArtifactError(f"instance '{name}' is not in {path}: the data was made from other assets "
                                "(rerun rule 'datagen')")
        flip = by_name[name].get("symmetry", {}).get("flip")
        if not isinstance(flip, bool):
            raise ArtifactError(f"{path} records no symmetry.flip for instance '{name}' (rerun rule 'assets')")
        out.append(flip)
    return np.asarray(out, dtype=bool)
