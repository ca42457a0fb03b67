"""Solids built as stacks of extruded planar profiles (slabs).

Every procedural asset in yodo (gear, battery, shaft, platform, battery receptacle) is a stack of
slabs along its z axis. One description yields both meshes:
- the render / ray-cast mesh: the boolean union of the extruded slabs (manifold3d), watertight;
- the collision shape: each slab's profile decomposed exactly into convex polygons, each extruded
  into a convex prism. Their union is the same solid, vertex for vertex.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d
import numpy as np
import trimesh

from yodo.geometry.polygon import ccw, convex_decomposition, to_shapely


@dataclass(frozen=True)
class Slab:
    """The region ``z0 <= z <= z1`` over a planar profile (outer ring minus holes), in metres."""

    z0: float
    z1: float
    outer: np.ndarray
    holes: tuple[np.ndarray, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if not self.z1 > self.z0:
            raise ValueError(f"slab needs z1 > z0, got z0={self.z0}, z1={self.z1}")
        to_shapely(self.outer, self.holes)  # raises on an invalid profile


def _slab_manifold(slab: Slab) -> manifold3d.Manifold:
    rings = [ccw(slab.outer)] + [ccw(h)[::-1] for h in slab.holes]
    section = manifold3d.CrossSection([r.astype(np.float64) for r in rings], manifold3d.FillRule.EvenOdd)
    return manifold3d.Manifold.extrude(section, slab.z1 - slab.z0).translate((0.0, 0.0, slab.z0))


def render_mesh(slabs: list[Slab]) -> trimesh.Trimesh:
    """Watertight triangle mesh of the union of the slabs."""
    if not slabs:
        raise ValueError("a solid needs at least one slab")
    solid = manifold3d.Manifold.batch_boolean([_slab_manifold(s) for s in slabs], manifold3d.OpType.Add)
    if solid.status() != manifold3d.Error.NoError:
        raise ValueError(f"manifold union failed: {solid.status()}")
    mesh = solid.to_mesh()
    out = trimesh.Trimesh(
        vertices=np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
        faces=np.asarray(mesh.tri_verts, dtype=np.int64),
        process=True,
    )
    return out


def convex_parts(slabs: list[Slab]) -> list[np.ndarray]:
    """Vertices (K, 3) of each convex prism whose union is the solid."""
    parts = []
    for slab in slabs:
        for poly in convex_decomposition(slab.outer, slab.holes):
            n = len(poly)
            bottom = np.column_stack([poly, np.full(n, slab.z0)])
            top = np.column_stack([poly, np.full(n, slab.z1)])
            parts.append(np.vstack([bottom, top]))
    return parts


def prism_mesh(vertices: np.ndarray) -> trimesh.Trimesh:
    """Closed, outward-facing triangle mesh of a prism from ``convex_parts`` (bottom ring, top ring)."""
    n = len(vertices) // 2
    i = np.arange(n)
    j = (i + 1) % n
    bottom = np.column_stack([np.zeros(n - 2, int), np.arange(2, n), np.arange(1, n - 1)])
    top = np.column_stack([np.full(n - 2, n), n + np.arange(1, n - 1), n + np.arange(2, n)])
    sides = np.vstack([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    return trimesh.Trimesh(vertices=vertices, faces=np.vstack([bottom, top, sides]), process=False)
