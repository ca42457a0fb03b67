"""SAPIEN (Vulkan rasteriser) backend of the camera, for machines with a rendering device.

It keeps its own render-only SAPIEN scene: one entity per actor, posed by set_pose /
mirror_sapien exactly like the ray-casting backend, so both are drop-in replacements. SAPIEN
supplies only geometry (the Position and Segmentation pictures); gray shading, texture and all
sensor noise come from `sensor_noise`, the same code the ray caster uses, so the two backends
produce statistically identical images. Normals come from finite differences of the position
map, so shading is approximate on silhouettes (where grazing dropout removes depth anyway).

Not exercised on machines without Vulkan: there construction raises one clear YodoError.
"""

from __future__ import annotations

import numpy as np

from yodo.errors import YodoError
from yodo.sim.camera import Camera, CameraConfig, Frame
from yodo.sim.sensor_noise import NoiseBank, Texture, apply_sensor_model, lambert, measurable, shade

# SAPIEN's camera entity looks along its +x with +z up; OpenCV's along +z with +y down.
CV_T_SAPIEN = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 1.0]])


def _normals_from_points(p: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit normals of an (H, W, 3) camera-frame point map, by central differences."""
    du = np.gradient(p, axis=1)
    dv = np.gradient(p, axis=0)
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=2, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


class SapienCamera(Camera):
    def __init__(self, cfg: CameraConfig):
        super().__init__(cfg)
        try:
            import sapien

            self._system = sapien.render.RenderSystem()
        except Exception as e:  # RuntimeError("failed to find a rendering device") headless
            raise YodoError(f"camera=sapien needs a Vulkan rendering device: {e}") from e
        self._sapien = sapien
        self._scene = sapien.Scene([self._system])
        mount = sapien.Entity()
        mount.name = "yodo_camera"
        self._cam = sapien.render.RenderCameraComponent(cfg.width, cfg.height)
        # Render well past the measuring range: the gray image sees beyond it, and gating to
        # [near_m, far_m] is the sensor model's job, as in the ray caster.
        self._cam.set_perspective_parameters(0.1 * cfg.near_m, 10.0 * cfg.far_m, cfg.fx, cfg.fy,
                                             cfg.cx, cfg.cy, 0.0)
        mount.add_component(self._cam)
        self._scene.add_entity(mount)
        self._mount = mount
        self._entities: dict[str, object] = {}
        self._info: dict[str, tuple] = {}  # name -> (albedo, texture, pose)
        self._by_scene_id: dict[int, str] = {}
        w, h = cfg.width, cfg.height
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        d = np.stack([(u - cfg.cx) / cfg.fx, (v - cfg.cy) / cfg.fy, np.ones_like(u)], -1)
        self._d_hat = (d / np.linalg.norm(d, axis=2, keepdims=True)).reshape(-1, 3).T
        self._rng = np.random.default_rng(cfg.seed)
        self._bank = NoiseBank(w * h, self._rng)
        ld = np.asarray(cfg.light_direction, dtype=np.float64)
        self._light_world = None if cfg.headlight else ld / np.linalg.norm(ld)
        self.set_camera_pose(np.eye(4))

    def _add_actor(self, name, mesh, *, albedo, static, actor_id):
        sapien = self._sapien
        v = np.asarray(mesh.vertices, np.float32)
        shape = sapien.render.RenderShapeTriangleMesh(
            v, np.asarray(mesh.faces, np.uint32), np.asarray(mesh.vertex_normals, np.float32),
            np.zeros((len(v), 2), np.float32),
            sapien.render.RenderMaterial(base_color=[albedo, albedo, albedo, 1.0]))
        body = sapien.render.RenderBodyComponent()
        body.attach(shape)
        entity = sapien.Entity()
        entity.name = name
        entity.add_component(body)
        self._scene.add_entity(entity)
        self._entities[name] = entity
        self._by_scene_id[int(entity.per_scene_id)] = name
        extent = float(np.linalg.norm(mesh.extents))
        self._info[name] = (albedo, Texture.for_actor(name, extent), np.eye(4), actor_id)

    def _set_pose(self, name, world_T_object):
        self._entities[name].set_pose(self._sapien.Pose(world_T_object.astype(np.float32)))
        albedo, tex, _, actor_id = self._info[name]
        self._info[name] = (albedo, tex, world_T_object, actor_id)

    def _remove_actor(self, name):
        entity = self._entities.pop(name)
        self._by_scene_id.pop(int(entity.per_scene_id), None)
        self._info.pop(name)
        self._scene.remove_entity(entity)

    def _camera_moved(self):
        T = (self.world_T_camera @ CV_T_SAPIEN).astype(np.float32)
        self._mount.set_pose(self._sapien.Pose(T))

    def _render(self, timestamp_s: float) -> Frame:
        cfg = self.cfg
        h, w = cfg.height, cfg.width
        self._scene.update_render()
        self._cam.take_picture()
        pos = self._cam.get_picture("Position")  # (H, W, 4): OpenGL camera xyz, depth-buffer w
        ids = self._cam.get_picture("Segmentation")[..., 1]  # per-scene entity id
        hit = (pos[..., 3] < 1.0).reshape(-1)
        p_cam = np.stack([pos[..., 0], -pos[..., 1], -pos[..., 2]], -1).astype(np.float32)
        z = p_cam[..., 2].reshape(-1)
        n_cam = _normals_from_points(p_cam).reshape(-1, 3).T
        seg = np.zeros(h * w, np.int32)
        gray = np.full(h * w, cfg.background_gray, np.float32)
        ok = np.zeros(h * w, bool)
        flat_ids = ids.reshape(-1)
        light_cam = None
        if self._light_world is not None:
            light_cam = self.world_T_camera[:3, :3].T @ self._light_world
        for scene_id, name in self._by_scene_id.items():
            idx = np.flatnonzero(hit & (flat_ids == scene_id))
            if idx.size == 0:
                continue
            albedo, tex, pose, actor_id = self._info[name]
            obj_T_cam = np.linalg.inv(pose) @ self.world_T_camera
            pts = p_cam.reshape(-1, 3)[idx].T
            p_local = obj_T_cam[:3, :3] @ pts + obj_T_cam[:3, 3:4]
            lam, cos_view = lambert(n_cam[:, idx], self._d_hat[:, idx], light_cam)
            seg[idx] = actor_id
            gray[idx] = shade(albedo, tex, p_local.astype(np.float32), lam, cfg)
            ok[idx] = measurable(z[idx], cos_view, cfg)
        depth, g = apply_sensor_model(z, gray, ok, cfg, self._bank)
        return Frame(gray=g.reshape(h, w), depth=depth.reshape(h, w),
                     segmentation=seg.reshape(h, w), intrinsics=self.intrinsics,
                     world_T_camera=self.world_T_camera.copy(), timestamp_s=timestamp_s)
