"""CPU camera for machines without Vulkan: Open3D ray casting plus a numpy rasteriser.

Speed on one core is the design driver. Open3D's RaycastingScene (Embree) costs ~150 ns per
ray on a box, ~250-350 ns on a ~1.5k-triangle robot link and ~800 ns on a gear of slivers, so a
full 640x480 cast is ~50 ms and a moving arm covering 8% of the frame ~10 ms. Hence:
  * static actors (table, receptacle) are ray cast once per camera pose, each in its own
    RaycastingScene of its LOCAL mesh (rays go into the actor frame: rigid, so the hit parameter
    is unchanged, and with camera rays (x, y, 1) it is z-depth), only for the pixels inside the
    projection of its convex hull; the result is cached;
  * dynamic actors are rasterised every frame (`raster.py`), which gives the same pixels and
    depths as casting (tested) for ~20-40% less time on the bench cell, then z-buffer merged
    over the cache;
  * a dynamic actor reaching behind the camera plane, where projection breaks, is ray cast.
Gray shading, texture and all sensor noise are `sensor_noise`'s, shared with the SAPIEN backend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from yodo.sim.camera import Camera, CameraConfig, Frame
from yodo.sim.raster import RasterMesh, rasterize
from yodo.sim.sensor_noise import (NoiseBank, Texture, apply_sensor_model, lambert, measurable,
                                   shade)

NTHREADS = 1  # the budget is one core; Open3D's default (0) takes them all
MAX_BOUND_VERTICES = 64  # beyond this a 26-DOP bounds the actor: projecting is cheaper


def _bound_vertices(vertices: np.ndarray) -> np.ndarray:
    """A few points whose convex hull contains the mesh: its hull's vertices, or a 26-DOP's.

    The 26-DOP (the slabs along the 13 axes of a 3x3x3 grid) has <= ~50 vertices and ~1.2x the
    hull's projected area: a few extra missing rays cost less than a 2-D hull of 1000 points.
    """
    v = np.asarray(vertices, np.float64)
    lo, hi = v.min(0), v.max(0)
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                    for z in (lo[2], hi[2])])
    try:
        hull = v[ConvexHull(v).vertices]
    except QhullError:  # flat or degenerate: its bounding box bounds it
        return box
    if len(hull) <= MAX_BOUND_VERTICES:
        return hull
    g = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                  if (i, j, k) > (0, 0, 0)], np.float64)
    g = np.concatenate([g, -g]) / np.linalg.norm(np.concatenate([g, -g]), axis=1)[:, None]
    offset = (hull @ g.T).max(0) + 1e-6  # pad: the bound must stay conservative in float
    try:
        pts = HalfspaceIntersection(np.hstack([g, -offset[:, None]]), hull.mean(0)).intersections
    except QhullError:
        return hull
    return np.unique(pts.round(9), axis=0)


@dataclass
class _Actor:
    name: str
    actor_id: int
    scene: o3d.t.geometry.RaycastingScene
    bound: np.ndarray  # (K, 3) local points whose convex hull contains the mesh
    albedo: float
    texture: Texture
    static: bool
    pose: np.ndarray
    raster: RasterMesh


class _Buffers:
    """Flat (H*W,) ideal images being z-buffer merged."""

    def __init__(self, n: int, background: float):
        self.rays = self.fragments = 0
        self.z = np.full(n, np.inf, np.float32)
        self.seg = np.zeros(n, np.int32)
        self.gray = np.full(n, background, np.float32)
        self.ok = np.zeros(n, bool)  # hit and measurable

    def load(self, other: "_Buffers") -> None:
        """Become a copy of other, reusing this one's memory (fresh pages fault, ~1 ms)."""
        self.rays = self.fragments = 0
        for name in ("z", "gray", "ok"):
            np.copyto(getattr(self, name), getattr(other, name))
        self.seg = other.seg.copy()  # handed out in the Frame, so always new


class RaycastCamera(Camera):
    def __init__(self, cfg: CameraConfig):
        super().__init__(cfg)
        w, h = cfg.width, cfg.height
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        # Pixel centres sit at integer coordinates (OpenCV), so the ray of pixel (u, v) is
        # ((u - cx)/fx, (v - cy)/fy, 1) and its hit parameter is z-depth.
        dx, dy = ((u - cfg.cx) / cfg.fx).ravel(), ((v - cfg.cy) / cfg.fy).ravel()
        self._dx, self._dy = dx.astype(np.float32), dy.astype(np.float32)
        self._dy_rows = self._dy[::w].copy()
        self._inv_norm = (1.0 / np.sqrt(dx * dx + dy * dy + 1.0)).astype(np.float32)
        self._actors: dict[str, _Actor] = {}
        self._static: _Buffers | None = None
        self._static_inv_z: np.ndarray | None = None
        self._work = _Buffers(w * h, cfg.background_gray)
        self._slot = np.zeros(w * h, np.int64)  # scratch for picking one z-buffer winner
        self._rng = np.random.default_rng(cfg.seed)
        self._bank = NoiseBank(w * h, self._rng)
        ld = np.asarray(cfg.light_direction, dtype=np.float64)
        self._light_world = None if cfg.headlight else ld / np.linalg.norm(ld)

    # -- actors -------------------------------------------------------------------------------
    def _add_actor(self, name, mesh, *, albedo, static, actor_id):
        scene = o3d.t.geometry.RaycastingScene(nthreads=NTHREADS)
        scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                            o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
        extent = float(np.linalg.norm(mesh.extents))
        self._actors[name] = _Actor(name, actor_id, scene, _bound_vertices(mesh.vertices), albedo,
                                    Texture.for_actor(name, extent), static, np.eye(4),
                                    RasterMesh.from_trimesh(mesh))
        if static:
            self._static = None

    def _set_pose(self, name, world_T_object):
        a = self._actors[name]
        a.pose = world_T_object
        if a.static:
            self._static = None

    def _remove_actor(self, name):
        if self._actors.pop(name).static:
            self._static = None

    def _camera_moved(self):
        self._static = None

    # -- casting ------------------------------------------------------------------------------
    def _pixels(self, pts_cam: np.ndarray) -> np.ndarray:
        """Flat indices of the pixel centres inside the projection of camera-frame points.

        Exact for a convex body given by its vertices: its projection is the 2-D hull of the
        projected vertices. All pixels when a point is behind the camera.
        """
        cfg = self.cfg
        z = pts_cam[:, 2]
        if np.any(z <= 1e-6):
            return np.arange(self._dx.size)
        uv = np.stack([cfg.fx * pts_cam[:, 0] / z + cfg.cx, cfg.fy * pts_cam[:, 1] / z + cfg.cy], 1)
        v0 = max(int(np.ceil(uv[:, 1].min())), 0)
        v1 = min(int(np.floor(uv[:, 1].max())), cfg.height - 1)
        if v0 > v1 or uv[:, 0].max() < 0 or uv[:, 0].min() > cfg.width - 1:
            return np.empty(0, np.int64)
        rows = np.arange(v0, v1 + 1)
        try:
            poly = uv[ConvexHull(uv).vertices]
            # Scanline: a row's span lies between the extreme crossings of the polygon's edges.
            a, b = poly, np.roll(poly, -1, axis=0)
            dy = b[:, 1] - a[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (rows[:, None] - a[None, :, 1]) / dy[None, :]
            x = a[None, :, 0] + t * (b[None, :, 0] - a[None, :, 0])
            ok = (t >= 0) & (t <= 1)
            lo = np.where(ok, x, np.inf).min(1)
            hi = np.where(ok, x, -np.inf).max(1)
        except QhullError:  # seen exactly edge-on: the bounding rectangle will do
            lo = np.full(rows.size, uv[:, 0].min())
            hi = np.full(rows.size, uv[:, 0].max())
        with np.errstate(invalid="ignore"):
            lo = np.maximum(np.ceil(lo - 1e-9), 0)
            hi = np.minimum(np.floor(hi + 1e-9), cfg.width - 1)
        n = np.where(hi >= lo, hi - lo + 1, 0).astype(np.int64)
        total = int(n.sum())
        starts = rows * cfg.width + np.where(n > 0, lo, 0).astype(np.int64)
        # Runs [start, start + n) without a Python loop or a mask over the bounding rectangle.
        return np.repeat(starts - (np.cumsum(n) - n), n) + np.arange(total)

    def _cast(self, a: _Actor, camera_T_obj: np.ndarray, buf: _Buffers) -> None:
        """Ray cast one actor into buf (static actors, and actors too near to rasterise)."""
        R, t = camera_T_obj[:3, :3], camera_T_obj[:3, 3]
        pts = a.bound @ R.T + t
        idx = self._pixels(pts)
        # Skip pixels where something already found is nearer than any part of this actor.
        idx = idx[buf.z[idx] > pts[:, 2].min()]
        if idx.size == 0:
            return
        buf.rays += idx.size
        # Rays into the actor frame: o = R^T (0 - t), d = R^T d_cam with d_cam = (dx, dy, 1).
        rays = np.empty((idx.size, 6), np.float32)
        rays[:, :3] = -(R.T @ t)
        dx, dy, Rf = self._dx[idx], self._dy[idx], R.astype(np.float32)
        for j in range(3):
            rays[:, 3 + j] = dx * Rf[0, j] + dy * Rf[1, j] + Rf[2, j]
        out = a.scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=NTHREADS)
        th = out["t_hit"].numpy()
        # A miss (inf) never wins; t ~ 0 is the camera centre lying on the surface itself.
        hit = np.flatnonzero((th < buf.z[idx]) & (th > 1e-6))
        if hit.size:
            n = np.take(out["primitive_normals"].numpy(), hit, axis=0).T
            self._write(a, camera_T_obj, idx[hit], th[hit], n, buf)

    def _write(self, a: _Actor, camera_T_obj, idx, z, n_local, buf: _Buffers) -> None:
        """Shade the surface of actor a seen at flat pixels idx at z-depth z into buf.

        n_local: (3, M) unit normals in the actor frame.
        """
        R = camera_T_obj[:3, :3].astype(np.float32)
        t_local = (camera_T_obj[:3, :3].T @ camera_T_obj[:3, 3]).astype(np.float32)
        z = z.astype(np.float32, copy=False)
        # Rows x, y, z of (3, M) data, written out: a BLAS matmul this size wakes OpenBLAS
        # threads on other cores. The camera-frame ray is (dx, dy, 1); shading is rotation
        # invariant, so it runs in the actor frame with the ray and the light moved there.
        dx, dy, inv_norm = self._dx[idx], self._dy[idx], self._inv_norm[idx]
        d_local = [dx * R[0, j] + dy * R[1, j] + R[2, j] for j in range(3)]
        p_local = [d * z - tj for d, tj in zip(d_local, t_local)]
        d_local = [d * inv_norm for d in d_local]
        light = None if self._light_world is None else a.pose[:3, :3].T @ self._light_world
        lam, cos_view = lambert(n_local.astype(np.float32), d_local, light)
        buf.z[idx] = z
        buf.seg[idx] = a.actor_id
        buf.gray[idx] = shade(a.albedo, a.texture, p_local, lam, self.cfg)
        buf.ok[idx] = measurable(z, cos_view, self.cfg)

    def _may_show(self, a: _Actor, camera_T_obj: np.ndarray, buf: _Buffers) -> bool:
        """Cheap whole-actor cull: False if its bound projects off the image or lies behind."""
        pts = a.bound @ camera_T_obj[:3, :3].T + camera_T_obj[:3, 3]
        z = pts[:, 2]
        if z.max() <= 0:
            return False
        if z.min() <= 1e-6:
            return True  # straddles the camera plane: let the caster decide
        cfg = self.cfg
        u = cfg.fx * pts[:, 0] / z + cfg.cx
        v = cfg.fy * pts[:, 1] / z + cfg.cy
        return bool(u.max() >= 0 and u.min() <= cfg.width - 1
                    and v.max() >= 0 and v.min() <= cfg.height - 1)

    def _rasterize(self, actors: list[_Actor], poses: list[np.ndarray], buf: _Buffers) -> list:
        """Rasterise actors into buf; returns those that must be ray cast instead."""
        frags, fallback = [], []
        for k, (a, cTo) in enumerate(zip(actors, poses)):
            if not self._may_show(a, cTo, buf):
                continue
            res = rasterize(a.raster, cTo, self.intrinsics, self._static_inv_z, self._dx,
                            self._dy_rows)
            if res is None:
                fallback.append(k)
            elif res[0].size:
                frags.append((k, *res))
        if frags:
            pix = np.concatenate([f[1] for f in frags])
            z = np.concatenate([f[2] for f in frags])
            face = np.concatenate([f[3] for f in frags])
            ends = np.cumsum([f[1].size for f in frags])
            buf.fragments += pix.size
            np.minimum.at(buf.z, pix, z)
            win = np.flatnonzero(z == buf.z[pix])
            # Ties (a shared edge, or coplanar faces) leave several winners per pixel: keep one.
            self._slot[pix[win]] = win
            win = win[self._slot[pix[win]] == win]
            # Fragments are grouped by actor, and win is sorted: split it at the group ends.
            for (k, *_), w in zip(frags, np.split(win, np.searchsorted(win, ends[:-1]))):
                if w.size:
                    a = actors[k]
                    self._write(a, poses[k], pix[w], z[w], np.take(a.raster.normals, face[w], 1),
                                buf)
        return fallback

    def _ideal(self) -> _Buffers:
        inv = np.linalg.inv(self.world_T_camera)
        rebuilt = self._static is None
        if rebuilt:
            self._static = _Buffers(self._dx.size, self.cfg.background_gray)
            for a in self._actors.values():
                if a.static:
                    self._cast(a, inv @ a.pose, self._static)
        buf = self._work
        buf.load(self._static)
        if rebuilt:  # the frame that paid for the cache reports its rays
            buf.rays = self._static.rays
            self._static_inv_z = (1.0 / self._static.z).astype(np.float32)  # inf -> 0
        dyn = [a for a in self._actors.values() if not a.static]
        poses = [inv @ a.pose for a in dyn]
        for k in self._rasterize(dyn, poses, buf):
            self._cast(dyn[k], poses[k], buf)
        return buf

    def _render(self, timestamp_s: float) -> Frame:
        buf = self._ideal()
        depth, gray = apply_sensor_model(buf.z, buf.gray, buf.ok, self.cfg, self._bank)
        h, w = self.cfg.height, self.cfg.width
        return Frame(gray=gray.reshape(h, w), depth=depth.reshape(h, w),
                     segmentation=buf.seg.reshape(h, w), intrinsics=self.intrinsics,
                     world_T_camera=self.world_T_camera.copy(), timestamp_s=timestamp_s,
                     meta={"rays_cast": buf.rays, "fragments": buf.fragments})
