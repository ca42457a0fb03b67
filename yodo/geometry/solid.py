"""Solids built as stacks of extruded planar profiles (slabs).

Every procedural asset in yodo (gear, battery, shaft, platform, battery receptacle) is a stack of
slabs along its z axis. One description yields both meshes:
- the render / ray-cast mesh: the boolean union of the extruded slabs (manifold3d), watertight;
- the collision shape: each slab's profile decomposed exactly into convex polygons, each extruded
  into a convex prism. Their union is the same solid, vertex for vertex.
The same description answers whether the solid is symmetric under a flip (``flip_symmetric``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d
import numpy as np
import shapely
import shapely.affinity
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
    mesh = solid.to_mesh64()  # float64: keep vertices exactly where the slabs put them
    out = trimesh.Trimesh(
        vertices=np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3],
        faces=np.asarray(mesh.tri_verts, dtype=np.int64),
        process=True,
    )
    return out


# PhysX drops a hull vertex that lies within ~0.0007 x the hull's size of its neighbours' plane
# (its cooking plane tolerance). A tall prism over a many-sided polygon (a shaft, a thin cell)
# would lose its polygon's vertices and shrink by tens of microns, so such prisms are cut into
# stacked ones small enough to keep every vertex, with a factor 2 of margin.
PHYSX_PLANE_TOLERANCE_REL = 7e-4


def _min_vertex_deviation(poly: np.ndarray) -> float:
    """Smallest distance of a vertex from the chord of its two neighbours."""
    a, b, c = np.roll(poly, 1, axis=0), poly, np.roll(poly, -1, axis=0)
    ac = c - a
    cross = np.abs(ac[:, 0] * (b - a)[:, 1] - ac[:, 1] * (b - a)[:, 0])
    return float((cross / np.linalg.norm(ac, axis=1)).min())


def convex_parts(slabs: list[Slab]) -> list[np.ndarray]:
    """Vertices (K, 3) of each convex prism whose union is the solid."""
    parts = []
    for slab in slabs:
        for poly in convex_decomposition(slab.outer, slab.holes):
            n = len(poly)
            height = slab.z1 - slab.z0
            # Cutting below the polygon's own width cannot shrink the tolerance any further.
            size_limit = max(_min_vertex_deviation(poly) / (2 * PHYSX_PLANE_TOLERANCE_REL),
                             float(np.ptp(poly, axis=0).max()))
            cuts = int(np.ceil(height / size_limit - 1e-9))
            zs = np.linspace(slab.z0, slab.z1, cuts + 1)
            for z0, z1 in zip(zs[:-1], zs[1:]):
                parts.append(np.vstack([np.column_stack([poly, np.full(n, z0)]),
                                        np.column_stack([poly, np.full(n, z1)])]))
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


# A solid counts as flip-symmetric when no part of the difference between it and its flipped copy
# is thicker than this, in z and across: twice the 0.02 mm to which gear profiles are simplified
# (a mirrored simplified ring lies within 0.04 mm of the ring), with margin, and far below a real
# feature such as a battery's terminal nub (>= 0.4 mm high) or a gear's hub.
FLIP_TOLERANCE_M = 5e-5


def _section(slabs: list[Slab], z: float):
    """The solid's cross-section at height ``z`` (a shapely geometry, possibly empty)."""
    return shapely.union_all([to_shapely(s.outer, s.holes) for s in slabs if s.z0 < z < s.z1])


def flip_symmetric(slabs: list[Slab], angles_rad) -> bool:
    """Whether a half turn about an in-plane axis through the bounding box centre, composed with a
    rotation about z by one of ``angles_rad``, maps the slab stack onto itself.

    The half turn about x maps (x, y, z) to (x, -y, z_lo + z_hi - z). Between consecutive slab ends
    and their mirror images both the solid and its flip are prisms, so they are compared on the
    cross-section at each such interval's midpoint: the flip fails where the difference holds a
    disk of radius FLIP_TOLERANCE_M over an interval longer than that.
    """
    if not slabs:
        raise ValueError("a solid needs at least one slab")
    lo, hi = min(s.z0 for s in slabs), max(s.z1 for s in slabs)
    ends = sorted({e for s in slabs for e in (s.z0, s.z1, lo + hi - s.z0, lo + hi - s.z1)})
    pairs = [(_section(slabs, 0.5 * (a + b)),
              shapely.affinity.scale(_section(slabs, lo + hi - 0.5 * (a + b)), 1.0, -1.0, origin=(0, 0)))
             for a, b in zip(ends[:-1], ends[1:]) if b - a > FLIP_TOLERANCE_M]

    def maps_onto_itself(angle: float) -> bool:
        return all(a.symmetric_difference(shapely.affinity.rotate(b, angle, origin=(0, 0), use_radians=True))
                   .buffer(-FLIP_TOLERANCE_M).is_empty for a, b in pairs)

    return any(maps_onto_itself(float(angle)) for angle in angles_rad)
