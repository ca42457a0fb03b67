"""Planar polygons and their exact convex decomposition.

Procedural shapes here are stacks of extruded planar profiles, so an exact convex decomposition
of each profile gives an exact convex decomposition of the solid. We triangulate with a
constrained Delaunay triangulation (shapely/GEOS), then merge triangles across internal edges
while the union stays convex (Hertel-Mehlhorn). The pieces' union is the profile itself: no
vertex is moved and no area is added, which keeps sub-millimetre clearances real in physics.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon


def regular_polygon(radius: float, segments: int, *, circumscribed: bool = False,
                    phase: float = 0.0) -> np.ndarray:
    """A CCW regular polygon about the origin.

    ``circumscribed=False`` puts the vertices on the circle (the solid never exceeds the radius,
    right for a shaft). ``circumscribed=True`` puts the edge midpoints on the circle (a hole never
    closes in beyond the radius, right for a bore).
    """
    if segments < 3:
        raise ValueError(f"a polygon needs at least 3 segments, got {segments}")
    angles = phase + 2.0 * np.pi * np.arange(segments) / segments
    r = radius / np.cos(np.pi / segments) if circumscribed else radius
    return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)


def rectangle(size_x: float, size_y: float, center=(0.0, 0.0)) -> np.ndarray:
    cx, cy = center
    hx, hy = size_x / 2.0, size_y / 2.0
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])


def simplify_ring(ring: np.ndarray, tolerance: float) -> np.ndarray:
    """Drop vertices within ``tolerance`` of the chord of their neighbours (Douglas-Peucker)."""
    simple = Polygon(ring).simplify(tolerance, preserve_topology=True)
    return np.asarray(simple.exterior.coords)[:-1]


def signed_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def ccw(ring: np.ndarray) -> np.ndarray:
    ring = np.asarray(ring, dtype=float)
    return ring if signed_area(ring) > 0 else ring[::-1].copy()


def to_shapely(outer: np.ndarray, holes: tuple[np.ndarray, ...] = ()) -> Polygon:
    poly = Polygon(ccw(outer), [ccw(h)[::-1] for h in holes])
    if not poly.is_valid:
        raise ValueError(f"invalid profile polygon: {shapely.is_valid_reason(poly)}")
    return poly


def _cross(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])


def _is_convex_ccw(ring: list[int], pts: list[tuple[float, float]], tol: float) -> bool:
    # Plain Python: these rings are short, and numpy's per-call overhead dominated the build.
    n = len(ring)
    return all(_cross(pts[ring[i - 1]], pts[ring[i]], pts[ring[(i + 1) % n]]) >= -tol for i in range(n))


def _drop_collinear(ring: list[int], pts: list[tuple[float, float]], tol: float) -> list[int]:
    out = list(ring)
    changed = True
    while changed and len(out) > 3:
        changed = False
        for i in range(len(out)):
            if abs(_cross(pts[out[i - 1]], pts[out[i]], pts[out[(i + 1) % len(out)]])) <= tol:
                del out[i]
                changed = True
                break
    return out


def convex_decomposition(outer: np.ndarray, holes: tuple[np.ndarray, ...] = ()) -> list[np.ndarray]:
    """Exact decomposition of a polygon with holes into convex CCW polygons (Hertel-Mehlhorn)."""
    poly = to_shapely(outer, holes)
    triangles = shapely.constrained_delaunay_triangles(poly)
    # Vertices come out of GEOS bit-identical to the input, so they index by value.
    index: dict[tuple[float, float], int] = {}
    pts_list: list[tuple[float, float]] = []

    def vid(xy) -> int:
        key = (float(xy[0]), float(xy[1]))
        if key not in index:
            index[key] = len(pts_list)
            pts_list.append(key)
        return index[key]

    pieces: list[list[int] | None] = []
    for tri in shapely.get_parts(triangles):
        a, b, c = tri.exterior.coords[:3]
        area2 = _cross(a, b, c)
        if abs(area2) <= 1e-18:
            continue
        pieces.append([vid(a), vid(b), vid(c)] if area2 > 0 else [vid(a), vid(c), vid(b)])
    pts = pts_list
    arr = np.asarray(pts_list)
    scale = float(np.ptp(arr, axis=0).max()) if len(arr) else 1.0
    tol = 1e-12 * scale * scale

    # Directed edge -> piece; an internal edge appears in both directions.
    edge_owner: dict[tuple[int, int], int] = {}
    for k, ring in enumerate(pieces):
        for i in range(len(ring)):
            edge_owner[(ring[i], ring[(i + 1) % len(ring)])] = k
    internal = sorted(
        {(min(u, v), max(u, v)) for (u, v) in edge_owner if (v, u) in edge_owner},
        key=lambda e: (-((pts[e[0]][0] - pts[e[1]][0]) ** 2 + (pts[e[0]][1] - pts[e[1]][1]) ** 2), e),
    )
    for u, v in internal:
        ka, kb = edge_owner.get((u, v)), edge_owner.get((v, u))
        if ka is None or kb is None or ka == kb:
            continue
        a, b = pieces[ka], pieces[kb]
        # a contains u->v, b contains v->u; splice b's chain into a between u and v.
        ia = a.index(u)
        ib = b.index(v)
        b_chain = [b[(ib + j) % len(b)] for j in range(len(b))]  # starts at v, ends just before... v->u->...
        # b_chain = v, u, x1, ..., xk ; merged = a up to u, then x1..xk from b, then v and rest of a.
        iu_in_b = b_chain.index(u)
        b_rest = b_chain[iu_in_b + 1:]
        a_rot = [a[(ia + j) % len(a)] for j in range(len(a))]  # u, v, ...
        merged = [u] + b_rest + a_rot[1:]
        if not _is_convex_ccw(merged, pts, tol):
            continue
        pieces[ka] = merged
        pieces[kb] = None
        for i in range(len(merged)):
            edge_owner[(merged[i], merged[(i + 1) % len(merged)])] = ka
        edge_owner.pop((u, v), None)
        edge_owner.pop((v, u), None)
    out = []
    for ring in pieces:
        if ring is None:
            continue
        out.append(arr[_drop_collinear(ring, pts, tol)])
    return out
