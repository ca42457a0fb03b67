"""CPU ray-casting camera on Open3D's RaycastingScene (Embree), for machines without Vulkan.

Speed is the design driver: Open3D costs ~180 ns per hitting ray on one core, so a full
640x480 cast is ~55 ms. Hence:
  * every actor gets its own RaycastingScene of its LOCAL mesh, built once; a pose change costs
    nothing (rebuilding a world-frame BVH of the cell, ~19k triangles, costs ~11 ms);
  * rays are transformed into the actor's frame instead (rigid transform, so the hit parameter t
    is unchanged, and with camera-frame directions (x, y, 1) t is z-depth directly);
  * an actor is cast only for the pixels inside the projection of its convex hull, and not where
    something already hit is nearer than the actor's nearest hull point;
  * static actors are cast once per camera pose and cached; only dynamic ones are cast per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh
from scipy.spatial import ConvexHull, QhullError

from yodo.sim.camera import Camera, CameraConfig, Frame
from yodo.sim.sensor_noise import NoiseBank, Texture, apply_sensor_model, lambert, shade

NTHREADS = 1  # the budget is one core; Open3D's default (0) takes them all


@dataclass
class _Actor:
    name: str
    actor_id: int
    scene: o3d.t.geometry.RaycastingScene
    hull: np.ndarray  # (K, 3) convex hull vertices, local frame
    albedo: float
    texture: Texture
    static: bool
    pose: np.ndarray


class _Buffers:
    """Flat (H*W,) ideal images being z-buffer merged."""

    def __init__(self, n: int, background: float):
        self.z = np.full(n, np.inf, np.float32)
        self.seg = np.zeros(n, np.int32)
        self.gray = np.full(n, background, np.float32)
        self.cos_view = np.zeros(n, np.float32)

    def copy(self) -> "_Buffers":
        out = object.__new__(_Buffers)
        out.z, out.seg, out.gray, out.cos_view = (
            self.z.copy(), self.seg.copy(), self.gray.copy(), self.cos_view.copy())
        return out


class RaycastCamera(Camera):
    def __init__(self, cfg: CameraConfig):
        super().__init__(cfg)
        w, h = cfg.width, cfg.height
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        # Pixel centres sit at integer coordinates (OpenCV), so the ray of pixel (u, v) is
        # ((u - cx)/fx, (v - cy)/fy, 1) and its hit parameter is z-depth.
        d = np.stack([(u - cfg.cx) / cfg.fx, (v - cfg.cy) / cfg.fy, np.ones_like(u)], -1)
        self._dirs = d.reshape(-1, 3).astype(np.float32)
        self._inv_norm = (1.0 / np.linalg.norm(d.reshape(-1, 3), axis=1)).astype(np.float32)
        self._cols = np.arange(w)
        self._actors: dict[str, _Actor] = {}
        self._static: _Buffers | None = None
        self._rng = np.random.default_rng(cfg.seed)
        self._bank = NoiseBank(w * h, self._rng)
        ld = np.asarray(cfg.light_direction, dtype=np.float64)
        self._light_world = None if cfg.headlight else ld / np.linalg.norm(ld)

    # -- actors -------------------------------------------------------------------------------
    def _add_actor(self, name, mesh, *, albedo, static, actor_id):
        scene = o3d.t.geometry.RaycastingScene(nthreads=NTHREADS)
        scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                            o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
        try:
            hull = np.asarray(mesh.convex_hull.vertices, np.float64)
        except QhullError:  # flat or degenerate mesh: its vertices bound it just as well
            hull = np.asarray(mesh.vertices, np.float64)
        extent = float(np.linalg.norm(mesh.extents))
        self._actors[name] = _Actor(name, actor_id, scene, hull, albedo,
                                    Texture.for_actor(name, extent), static, np.eye(4))
        if static:
            self._static = None

    def _set_pose(self, name, world_T_object):
        a = self._actors[name]
        a.pose = world_T_object
        if a.static:
            self._static = None

    def _camera_moved(self):
        self._static = None

    # -- casting ------------------------------------------------------------------------------
    def _pixels(self, pts_cam: np.ndarray) -> np.ndarray | None:
        """Flat indices of the pixel centres inside the projection of camera-frame points.

        Exact for convex hulls: the projection of a convex body lies in the 2-D hull of its
        projected vertices. Returns None for all pixels when a point is behind the camera.
        """
        cfg = self.cfg
        z = pts_cam[:, 2]
        if np.any(z <= 1e-6):
            return None
        uv = np.stack([cfg.fx * pts_cam[:, 0] / z + cfg.cx, cfg.fy * pts_cam[:, 1] / z + cfg.cy], 1)
        v0 = max(int(np.ceil(uv[:, 1].min())), 0)
        v1 = min(int(np.floor(uv[:, 1].max())), cfg.height - 1)
        u0 = max(int(np.ceil(uv[:, 0].min())), 0)
        u1 = min(int(np.floor(uv[:, 0].max())), cfg.width - 1)
        if v0 > v1 or u0 > u1:
            return np.empty(0, np.int64)
        try:
            poly = uv[ConvexHull(uv).vertices]
        except QhullError:  # degenerate (seen edge-on): fall back to the bounding rectangle
            poly = None
        rows = np.arange(v0, v1 + 1, dtype=np.float64)
        if poly is None:
            lo = np.full(rows.size, float(u0))
            hi = np.full(rows.size, float(u1))
        else:
            # Scanline: each row's span is between the extreme crossings of the polygon edges.
            a, b = poly, np.roll(poly, -1, axis=0)
            dy = b[:, 1] - a[:, 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (rows[:, None] - a[None, :, 1]) / dy[None, :]
            x = a[None, :, 0] + t * (b[None, :, 0] - a[None, :, 0])
            ok = (t >= 0) & (t <= 1) & (dy[None, :] != 0)
            lo = np.where(ok, x, np.inf).min(1)
            hi = np.where(ok, x, -np.inf).max(1)
        cols = self._cols[u0:u1 + 1]
        mask = (cols[None, :] >= lo[:, None] - 1e-9) & (cols[None, :] <= hi[:, None] + 1e-9)
        r, c = np.nonzero(mask)
        return (r + v0) * cfg.width + (c + u0)

    def _cast(self, a: _Actor, buf: _Buffers) -> None:
        camera_T_obj = np.linalg.inv(self.world_T_camera) @ a.pose
        R, t = camera_T_obj[:3, :3], camera_T_obj[:3, 3]
        pts = a.hull @ R.T + t
        idx = self._pixels(pts)
        if idx is None:
            idx = np.arange(self._dirs.shape[0])
        if idx.size:
            # Skip pixels where something already found is nearer than any part of this actor.
            idx = idx[buf.z[idx] > pts[:, 2].min()]
        if idx.size == 0:
            return
        # Rays into the actor frame: o = R^T (0 - t), d = R^T d_cam (row form d_cam @ R).
        rays = np.empty((idx.size, 6), np.float32)
        rays[:, :3] = -(R.T @ t)
        d = self._dirs[idx] @ R.astype(np.float32)
        rays[:, 3:] = d
        out = a.scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=NTHREADS)
        th = out["t_hit"].numpy()
        hit = th < buf.z[idx]  # inf on a miss never wins
        if not hit.any():
            return
        idx, th, d = idx[hit], th[hit], d[hit]
        n = out["primitive_normals"].numpy()[hit]
        d_hat = d * self._inv_norm[idx, None]
        # Lighting is rotation invariant, so shade in the actor frame with the light moved there.
        light = None if self._light_world is None else a.pose[:3, :3].T @ self._light_world
        lam, cos_view = lambert(n, d_hat, light)
        p_local = rays[hit, :3] + th[:, None] * d
        buf.z[idx] = th
        buf.seg[idx] = a.actor_id
        buf.gray[idx] = shade(a.albedo, a.texture, p_local, lam, self.cfg)
        buf.cos_view[idx] = cos_view

    def _ideal(self) -> _Buffers:
        if self._static is None:
            self._static = _Buffers(self._dirs.shape[0], self.cfg.background_gray)
            for a in self._actors.values():
                if a.static:
                    self._cast(a, self._static)
        buf = self._static.copy()
        # Nearest first, so the skip test in _cast prunes the actors behind.
        inv = np.linalg.inv(self.world_T_camera)
        dyn = [a for a in self._actors.values() if not a.static]
        dyn.sort(key=lambda a: float((inv @ a.pose)[2, 3]))
        for a in dyn:
            self._cast(a, buf)
        return buf

    def _render(self, timestamp_s: float) -> Frame:
        buf = self._ideal()
        hit = buf.seg > 0
        depth, gray = apply_sensor_model(buf.z, buf.gray, buf.cos_view, hit, self.cfg, self._bank)
        h, w = self.cfg.height, self.cfg.width
        return Frame(gray=gray.reshape(h, w), depth=depth.reshape(h, w),
                     segmentation=buf.seg.reshape(h, w), intrinsics=self.intrinsics,
                     world_T_camera=self.world_T_camera.copy(), timestamp_s=timestamp_s)
