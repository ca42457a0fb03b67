"""A vectorised numpy scanline rasteriser that gives what a pinhole ray cast would give.

Open3D's ray caster costs ~250-350 ns per ray that hits a ~1.5k-triangle robot link on one core;
a moving arm covering 10% of a 640x480 frame is then 10 ms of casting alone. Rasterising the same
triangles costs per covered pixel a handful of numpy element operations instead.

Exactness: a pixel is covered by a triangle iff its centre lies in the projected triangle, edges
included, and its z-depth is read off the triangle's plane (1/z is affine in the normalised image
coordinates), which is the ray cast's answer up to float rounding. Every edge crossing is computed
from the edge's lower endpoint with the edge's own slope, so two triangles sharing an edge get
bit-identical crossings: no cracks, and a pixel centre on a shared edge is covered by both, which
the z-buffer resolves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RasterMesh:
    # Stored as rows ((3, V), (3, F)): numpy is fast on 1-D columns and slow on (N, 3) rows.
    vertices: np.ndarray  # (3, V) float64, local frame
    corners: tuple  # three (F,) int64 vertex index columns
    normals: np.ndarray  # (3, F) float64 unit face normals, local frame (zero if degenerate)
    cull: bool  # back faces may be dropped: only for closed meshes with consistent winding

    @classmethod
    def from_trimesh(cls, mesh) -> "RasterMesh":
        v = np.asarray(mesh.vertices, np.float64)
        f = np.asarray(mesh.faces, np.int64)
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
        cull = bool(mesh.is_watertight and mesh.is_winding_consistent)
        if cull and mesh.volume < 0:  # inside-out winding: flip so normals point out
            n = -n
        corners = tuple(np.ascontiguousarray(f[:, k]) for k in range(3))
        return cls(np.ascontiguousarray(v.T), corners, np.ascontiguousarray(n.T), cull)


def _runs(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(owner, value) for the concatenated runs start[i] + [0, counts[i]), no Python loop."""
    owner = np.repeat(np.arange(counts.size), counts)
    value = (starts - (np.cumsum(counts) - counts))[owner]
    value += np.arange(owner.size)
    return owner, value


def rasterize(mesh: RasterMesh, camera_T_obj: np.ndarray, intr, inv_zbuf: np.ndarray,
              dx: np.ndarray, dy_rows: np.ndarray, min_z: float = 1e-3):
    """Candidate fragments of a mesh nearer than a depth buffer: (pixel, z-depth, face index).

    inv_zbuf: flat (H*W,) float32 1/depth found so far (0: nothing); comparing inverse depths
    spares a division per rejected fragment. dx: flat (H*W,) float32 (u - cx)/fx of every
    pixel; dy_rows: (H,) float32 (v - cy)/fy of every row. Returns None when a vertex is nearer
    than min_z (the projection would wrap): the caller must ray cast instead.
    """
    R, t = camera_T_obj[:3, :3], camera_T_obj[:3, 3]
    # Transforms written out per row: a BLAS matmul this size wakes OpenBLAS threads.
    vx, vy, vz = mesh.vertices
    x, y, z = (R[j, 0] * vx + R[j, 1] * vy + R[j, 2] * vz + t[j] for j in range(3))
    if z.min() < min_z:
        return None
    W, H = intr.width, intr.height
    u = intr.fx * x / z + intr.cx
    v = intr.fy * y / z + intr.cy
    i0, i1, i2 = mesh.corners
    nx, ny, nz = mesh.normals
    nc = [R[j, 0] * nx + R[j, 1] * ny + R[j, 2] * nz for j in range(3)]
    d = nc[0] * x[i0] + nc[1] * y[i0] + nc[2] * z[i0]  # face plane: nc . X = d
    fi = None
    if mesh.cull:
        fi = np.flatnonzero(d < 0)
        i0, i1, i2 = i0[fi], i1[fi], i2[fi]
    u0, u1, u2, v0, v1, v2 = u[i0], u[i1], u[i2], v[i0], v[i1], v[i2]
    # Sort each face's corners by v (top 0, middle 1, bottom 2): a 3-element bubble sort.
    for a, b in ((0, 1), (1, 2), (0, 1)):
        vs, us = [v0, v1, v2], [u0, u1, u2]
        m = vs[a] > vs[b]
        vs[a], vs[b] = np.where(m, vs[b], vs[a]), np.where(m, vs[a], vs[b])
        us[a], us[b] = np.where(m, us[b], us[a]), np.where(m, us[a], us[b])
        (v0, v1, v2), (u0, u1, u2) = vs, us
    on = (np.ceil(v0) <= np.floor(v2)) & (v2 >= 0) & (v0 <= H - 1)
    on &= (np.maximum(np.maximum(u0, u1), u2) >= 0) & (np.minimum(np.minimum(u0, u1), u2) <= W - 1)
    sel = np.flatnonzero(on)
    if sel.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.float32), np.empty(0, np.int64)
    u0, u1, u2, v0, v1, v2 = (arr[sel] for arr in (u0, u1, u2, v0, v1, v2))
    face = sel if fi is None else fi[sel]

    def slope(ua, va, ub, vb):  # 0 for a horizontal edge: it is then only read at its own row
        dv = vb - va
        return np.divide(ub - ua, dv, out=np.zeros_like(dv), where=dv > 0)

    s02 = slope(u0, v0, u2, v2)
    # Split each face at its middle corner: above it the span runs between the long edge 0-2
    # and edge 0-1, below it between 0-2 and 1-2. Each half has two fixed edges, so a row needs
    # no branch. An edge is always evaluated from its lower corner, for bit-identical crossings.
    top = np.maximum(np.ceil(v0), 0)
    mid = np.clip(np.ceil(v1), top, None)  # first row of the lower half
    bot = np.minimum(np.floor(v2), H - 1)
    start = np.concatenate([top, mid]).astype(np.int64)
    count = np.maximum(np.concatenate([np.minimum(mid, bot + 1) - top, bot - mid + 1]), 0)
    ua, va, sa = np.concatenate([u0, u0]), np.concatenate([v0, v0]), np.concatenate([s02, s02])
    ub, vb = np.concatenate([u0, u1]), np.concatenate([v0, v1])
    sb = np.concatenate([slope(u0, v0, u1, v1), slope(u1, v1, u2, v2)])
    hface = np.concatenate([face, face])
    # 1/z = A*dx + B*dy + C on the face plane, with (dx, dy) the normalised image coordinates.
    with np.errstate(divide="ignore", invalid="ignore"):  # d = 0: degenerate; NaN z is dropped
        inv_d = 1.0 / d[hface]
        A, B, C = [(np.take(nc[k], hface) * inv_d).astype(np.float32) for k in range(3)]
    # One (half-face, row) pair per covered row.
    p, row = _runs(start, count.astype(np.int64))
    y = row.astype(np.float64)
    x1 = ua[p] + (y - va[p]) * sa[p]
    x2 = ub[p] + (y - vb[p]) * sb[p]
    c0 = np.maximum(np.ceil(np.minimum(x1, x2)), 0).astype(np.int64)
    n = np.maximum(np.minimum(np.floor(np.maximum(x1, x2)), W - 1).astype(np.int64) - c0 + 1, 0)
    a = A[p]
    c = B[p] * dy_rows[row] + C[p]
    q, pix = _runs(row * W + c0, n)
    iz = a[q] * dx[pix] + c[q]
    with np.errstate(invalid="ignore"):
        near = np.flatnonzero(iz > inv_zbuf[pix])  # NaN (degenerate face) is never nearer
    return pix[near], 1.0 / iz[near], hface[p[q[near]]]
