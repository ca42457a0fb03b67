"""The simulated depth + gray camera that stands in for the paper's Photoneo PhoXi.

All backends share this interface: actors are triangle meshes in their own local frame, posed by
4x4 world_T_object matrices that the caller mirrors from SAPIEN every frame. The camera frame is
OpenCV's (x right, y down, z forward); depth is z-depth in metres with 0 meaning "no measurement".
The sensor model (depth noise, dropout, shading) lives in `sensor_noise` so every backend degrades
its ideal images the same way.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import trimesh

from yodo.errors import ConfigError, require
from yodo.observation import Frame, Intrinsics  # noqa: F401  (re-exported: the camera's output types)


@dataclass
class CameraConfig:
    backend: str = "raycast"  # "raycast" (Open3D, CPU) or "sapien" (needs a Vulkan device)
    # PhoXi M-class at 640x480: ~49 x 38 deg field of view.
    width: int = 640
    height: int = 480
    fx: float = 700.0
    fy: float = 700.0
    cx: float = 319.5
    cy: float = 239.5
    # Measuring range; depth outside it reads 0 (the gray image still shows the surface).
    near_m: float = 0.3
    far_m: float = 1.5
    rate_hz: float = 10.0  # the paper tracks at the camera's 10 Hz
    # Depth noise: sigma(z) = depth_noise_sigma_m * (z / 1 m)^2, the quadratic growth of a
    # triangulating (structured-light) sensor, 0.2 mm at 1 m.
    depth_noise_sigma_m: float = 0.0002
    dropout_rate: float = 0.01  # fraction of measured pixels that randomly read 0
    # Structured light loses the pattern on surfaces seen edge-on: pixels whose view ray makes
    # more than this angle with the surface normal read 0.
    grazing_dropout_deg: float = 80.0
    gray_noise_sigma: float = 2.0  # in 8-bit gray levels
    ambient: float = 0.25
    diffuse: float = 0.75
    headlight: bool = True  # light at the camera centre; else a fixed world direction
    light_direction: tuple[float, float, float] = (0.3, -0.2, 1.0)  # towards the light, world
    texture_contrast: float = 0.5  # amplitude of the procedural albedo texture, 0 = flat
    background_gray: float = 0.0  # gray level where no surface is hit
    seed: int = 0


def validate(cfg: CameraConfig, prefix: str = "camera") -> None:
    """Raise ConfigError naming the first impossible value."""

    def key(name: str) -> str:
        return f"{prefix}.{name}" if prefix else name

    require(cfg.backend in ("raycast", "sapien"), key("backend"),
            f"unknown backend {cfg.backend!r}; expected 'raycast' or 'sapien'")
    for name in ("width", "height"):
        v = getattr(cfg, name)
        require(isinstance(v, int) and v > 0, key(name), f"must be a positive integer, got {v!r}")
    for name in ("fx", "fy", "rate_hz"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v > 0, key(name), f"must be > 0, got {v!r}")
    for name in ("cx", "cy"):
        require(math.isfinite(getattr(cfg, name)), key(name), "must be finite")
    require(math.isfinite(cfg.near_m) and cfg.near_m > 0, key("near_m"),
            f"must be > 0, got {cfg.near_m!r}")
    require(math.isfinite(cfg.far_m) and cfg.far_m > cfg.near_m, key("far_m"),
            f"must be > near_m ({cfg.near_m}), got {cfg.far_m!r}")
    for name in ("depth_noise_sigma_m", "gray_noise_sigma", "ambient", "diffuse",
                 "texture_contrast"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v >= 0, key(name), f"must be >= 0, got {v!r}")
    require(0.0 <= cfg.dropout_rate <= 1.0, key("dropout_rate"),
            f"must be in [0, 1], got {cfg.dropout_rate!r}")
    require(0.0 < cfg.grazing_dropout_deg <= 90.0, key("grazing_dropout_deg"),
            f"must be in (0, 90], got {cfg.grazing_dropout_deg!r}")
    require(0.0 <= cfg.background_gray <= 255.0, key("background_gray"),
            f"must be in [0, 255], got {cfg.background_gray!r}")
    ld = np.asarray(cfg.light_direction, dtype=float)
    require(ld.shape == (3,) and np.all(np.isfinite(ld)) and np.linalg.norm(ld) > 0,
            key("light_direction"), "must be a non-zero 3-vector")
    require(isinstance(cfg.seed, int), key("seed"), f"must be an integer, got {cfg.seed!r}")


def sapien_pose_matrix(entity) -> np.ndarray:
    """world_T_object of a SAPIEN entity (or any object with a .pose or get_pose())."""
    pose = entity.pose if hasattr(entity, "pose") else entity.get_pose()
    return np.asarray(pose.to_transformation_matrix(), dtype=np.float64)


_BOTTOM = np.array([0.0, 0.0, 0.0, 1.0])


def check_pose(T, what: str) -> np.ndarray:
    """T as a float64 4x4 rigid transform, or ValueError. Called per actor per frame: cheap."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"{what}: expected a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    # float32 SAPIEN poses are orthonormal to ~1e-7; 1e-4 only rejects real mistakes.
    if (det < 0 or np.abs(R.T @ R - np.eye(3)).max() > 1e-4
            or np.abs(T[3] - _BOTTOM).max() > 1e-9):
        raise ValueError(f"{what}: not a rigid transform (rotation block or bottom row)")
    return T


class Camera(ABC):
    """A posed pinhole depth + gray camera over a set of named mesh actors."""

    def __init__(self, cfg: CameraConfig):
        validate(cfg)
        self.cfg = cfg
        self.intrinsics = Intrinsics.from_config(cfg)
        self.world_T_camera = np.eye(4)
        self._last_render_s: float | None = None
        self._ids: dict[str, int] = {}

    # -- actors -------------------------------------------------------------------------------
    def add_actor(self, name: str, mesh: trimesh.Trimesh, *, albedo: float = 0.6,
                  static: bool = False, actor_id: int | None = None) -> int:
        """Register a mesh (in its local frame) and return its segmentation id (> 0).

        static: the actor never moves while the camera is still, so a backend may cache it.
        """
        if name in self._ids:
            raise ValueError(f"actor {name!r} already added")
        if actor_id is None:
            actor_id = max(self._ids.values(), default=0) + 1
        if actor_id <= 0 or actor_id in self._ids.values():
            raise ValueError(f"actor id {actor_id} must be > 0 and unique")
        if not 0.0 <= albedo <= 1.0:
            raise ValueError(f"albedo of {name!r} must be in [0, 1], got {albedo}")
        if len(mesh.faces) == 0:
            raise ValueError(f"mesh of {name!r} has no triangles")
        self._add_actor(name, mesh, albedo=float(albedo), static=static, actor_id=int(actor_id))
        self._ids[name] = int(actor_id)
        return int(actor_id)

    def remove_actor(self, name: str) -> None:
        """Forget an actor, so one camera can serve a stream of scenes (data generation)."""
        if name not in self._ids:
            raise KeyError(f"unknown actor {name!r}")
        self._remove_actor(name)
        del self._ids[name]

    def actor_ids(self) -> dict[str, int]:
        return dict(self._ids)

    def set_pose(self, name: str, world_T_object) -> None:
        if name not in self._ids:
            raise KeyError(f"unknown actor {name!r}")
        self._set_pose(name, check_pose(world_T_object, f"pose of {name!r}"))

    def set_camera_pose(self, world_T_camera) -> None:
        self.world_T_camera = check_pose(world_T_camera, "camera pose")
        self._camera_moved()

    def mirror_sapien(self, entities: dict) -> None:
        """Copy the current pose of each SAPIEN entity into the actor of the same name."""
        for name, entity in entities.items():
            self.set_pose(name, sapien_pose_matrix(entity))

    def reseed(self, seed) -> None:
        """Restart the per-frame noise draws from ``seed`` (an int or a sequence of ints).

        Frames are a function of the seed and the call sequence; reseeding before each frame
        of a data set makes a frame depend only on its own seed, whichever worker renders it.
        """
        self._reseed(np.random.default_rng(seed))

    # -- frames -------------------------------------------------------------------------------
    def render(self, timestamp_s: float = 0.0) -> Frame:
        frame = self._render(float(timestamp_s))
        self._last_render_s = float(timestamp_s)
        return frame

    def due(self, sim_time_s: float) -> bool:
        """Whether a frame is due at rate_hz, given the timestamp of the last render."""
        if self._last_render_s is None:
            return True
        # The tolerance absorbs float drift of a sim clock summed from fixed physics steps.
        period = 1.0 / self.cfg.rate_hz
        return sim_time_s - self._last_render_s >= period - 1e-6 * period

    # -- backend hooks ------------------------------------------------------------------------
    @abstractmethod
    def _add_actor(self, name, mesh, *, albedo, static, actor_id) -> None: ...

    @abstractmethod
    def _set_pose(self, name: str, world_T_object: np.ndarray) -> None: ...

    @abstractmethod
    def _remove_actor(self, name: str) -> None: ...

    def _reseed(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._bank.rng = rng

    def _camera_moved(self) -> None:
        pass

    @abstractmethod
    def _render(self, timestamp_s: float) -> Frame: ...


def make_camera(cfg: CameraConfig) -> Camera:
    validate(cfg)
    if cfg.backend == "raycast":
        from yodo.sim.raycast_camera import RaycastCamera

        return RaycastCamera(cfg)
    if cfg.backend == "sapien":
        from yodo.sim.sapien_camera import SapienCamera

        return SapienCamera(cfg)
    raise ConfigError("camera.backend", f"unknown backend {cfg.backend!r}")


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """world_T_camera of an OpenCV camera at eye looking at target, image 'up' towards up."""
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: view direction is parallel to up")
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    T[:3, 3] = eye
    return T
