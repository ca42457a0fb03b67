"""What a sensor hands to perception and policy code: neutral types, no simulator inside.

Perception and policy may import this module; they may not import ``yodo.sim`` (the boundary in
``yodo.boundary``). The camera backends in ``yodo.sim`` produce these types.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_config(cls, cfg) -> "Intrinsics":
        """From any config with fx, fy, cx, cy, width, height (e.g. a CameraConfig)."""
        return cls(cfg.fx, cfg.fy, cfg.cx, cfg.cy, cfg.width, cfg.height)


@dataclass
class Frame:
    """One camera frame.

    gray: (H, W) uint8 intensity. depth: (H, W) float32 z-depth in metres, 0 = missing.
    segmentation: (H, W) int32 actor id of the visible surface, 0 = background. It is ground
    truth FOR LABELS AND SCORING ONLY: a real PhoXi gives no such image, so no perception or
    tracking code may read it.
    world_T_camera: 4x4, OpenCV camera frame (x right, y down, z forward).
    """

    gray: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: Intrinsics
    world_T_camera: np.ndarray
    timestamp_s: float = 0.0
    meta: dict = field(default_factory=dict)


@dataclass
class Observation:
    """What a policy gets each control step: a camera frame (with the camera's calibration to
    the robot base in ``frame.world_T_camera``; the world is the base frame) and the robot's
    own state. No simulator ground truth."""

    frame: Frame
    arm_qpos: np.ndarray  # (7,) rad
    gripper_opening_m: float  # distance between the finger pads
    timestamp_s: float
    # Each finger's joint state: its pad's distance from the gripper's centre plane (left along
    # the TCP's +y, right along -y). None where a recording kept only the opening.
    finger_qpos: np.ndarray | None = None
