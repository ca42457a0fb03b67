"""The method's first look at a test scene (paper Sec. IV-B, IV-C): segment the test object in
the first frame and estimate its 9D pose with NUNOCS.

The background is a frame of the cell taken before the object was placed (a real cell captures
its empty table once); the robot's own pixels come from its kinematics at the measured joints
(`perception.robot_mask`). The object is the largest cluster on the table that a category's
object could be. NUNOCS gives the pose of the category frame (the NUNOCS box) and each point's
NUNOCS coordinates, `f_test`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from yodo.observation import Frame, Observation
from yodo.perception.cloud import rigid
from yodo.perception.segmentation import Segment, SegmentationConfig, object_on_table


@dataclass
class ObserveConfig:
    # The tracker's tolerance (1 mm + 0.1 %): 3 mm + 0.5 % takes most of a thin gear lying flat.
    segmentation: SegmentationConfig = field(default_factory=lambda: SegmentationConfig(
        background_tol_m=0.001, background_tol_rel=0.001))
    max_object_m: float = 0.12  # no object of the categories is wider across
    max_object_height_m: float = 0.07
    robot_front_tol_m: float = 0.001
    robot_margin_m: float = 0.001


@dataclass
class StartEstimate:
    segment: Segment
    pose: object  # nunocs.infer.NunocsPose (camera frame)
    world_T_box: np.ndarray  # the category frame in the world

    @property
    def extents(self) -> np.ndarray:
        return self.pose.extents


def robot_free(obs: Observation, masker) -> Frame:
    """The observation's frame with the robot's own pixels taken out of the depth."""
    frame = obs.frame
    K = frame.intrinsics
    robot = masker.mask(frame, obs.arm_qpos, obs.gripper_opening_m,
                        (0, 0, K.width - 1, K.height - 1))
    return Frame(frame.gray, np.where(robot, 0.0, frame.depth).astype(np.float32),
                 frame.segmentation, K, frame.world_T_camera, frame.timestamp_s)


def estimate_start(obs: Observation, background_depth: np.ndarray, nunocs_model, masker,
                   cfg: ObserveConfig | None = None) -> StartEstimate:
    from yodo.nunocs.infer import predict

    cfg = cfg or ObserveConfig()
    frame = robot_free(obs, masker)
    seg = object_on_table(frame, background_depth=background_depth, cfg=cfg.segmentation,
                          max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
    pose = predict(nunocs_model, seg.points_camera)
    return StartEstimate(seg, pose, rigid(np.asarray(frame.world_T_camera) @ pose.camera_T_nunocs))
