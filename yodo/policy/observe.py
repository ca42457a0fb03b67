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
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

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
    # Put NUNOCS's box of an object lying on its side on the axis that its points show, level
    # (``on_its_side``).
    on_its_side: bool = True
    # A solid of revolution whose estimated axis is this near the vertical rests on a face: its
    # axis is set vertical, about the box's centre (``upright_on_face``). None: as NUNOCS has it.
    upright_within_deg: Optional[float] = 45.0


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


def on_its_side(points_world: np.ndarray, world_T_box: np.ndarray, extents=None, *,
                lying_deg: float = 20.0, wall_fraction: float = 0.6, loss_m: float = 5e-4,
                fit_m: float = 0.001) -> np.ndarray:
    """world_T_box put on the axis of a solid of revolution lying on its side, as its points
    show it: a cylinder fitted to the wall's points, its axis level (a cell on its side lies on
    its body: its axis is parallel to the table).

    Every instance of the categories is a solid of revolution about its z (the NUNOCS
    symmetry). Of a cell on its side the camera sees the upper half of its cylinder, and NUNOCS
    puts the axis 2.2 mm (median; p90 3.6 mm) off across it, towards what it sees, and tilts the
    fat, short cells' axes by 6-8 degrees (median; up to 14). The fit (robust least squares of
    the points' distance from a level axis against a radius: the axis' yaw and place, the
    radius) takes the points of the middle ``wall_fraction`` of the length (the ends and the nub
    are no wall), twice, the second time along the first fit's axis; along the axis, the centre
    is midway between the points' extremes; the polarity is NUNOCS's. An upright object (a gear
    on its face) is left as NUNOCS has it.

    The fit stays near NUNOCS's box (``extents``: its radius within a factor of two, its axis
    within a box length), and one whose points lie a median ``fit_m`` or more off the cylinder is
    no fit: NUNOCS's box is kept. A weak net (the smoke profile's) put the axis 90 degrees off,
    and an unbounded fit ran to a radius of metres.
    """
    from scipy.optimize import least_squares

    T = np.array(world_T_box, np.float64)
    axis, c = T[:3, 2], T[:3, 3]
    if abs(axis[2]) > np.sin(np.radians(lying_deg)):
        return T
    pts = np.asarray(points_world, np.float64)

    def level(yaw):
        return np.array([np.cos(yaw), np.sin(yaw), 0.0])

    def residuals(x, wall):  # x: yaw, a point of the axis (3), radius
        d = wall - x[1:4]
        u = level(x[0])
        return np.linalg.norm(d - np.outer(d @ u, u), axis=1) - x[4]

    e = np.asarray(extents, np.float64) if extents is not None else None
    x = np.r_[np.arctan2(axis[1], axis[0]), c, 0.0]
    for _ in range(2):
        u = level(x[0])
        s = (pts - x[1:4]) @ u
        lo, hi = np.percentile(s, [0.5, 99.5])
        wall = pts[np.abs(s - (lo + hi) / 2) < wall_fraction * (hi - lo) / 2]
        if len(wall) < 20:
            return T
        if x[4] == 0.0:  # the radius to start from: NUNOCS's, or half the wall's width across
            x[4] = (e[:2].mean() / 2 if e is not None else
                    max(1e-3, np.ptp(wall @ np.cross([0.0, 0.0, 1.0], u)) / 2))
            reach = e.max() if e is not None else 4 * x[4]
            lower = np.r_[-np.inf, c - reach, x[4] / 2]
            upper = np.r_[np.inf, c + reach, x[4] * 2]
        x = least_squares(residuals, np.clip(x, lower + 1e-12, upper - 1e-12), args=(wall,),
                          loss="soft_l1", f_scale=loss_m, x_scale=[0.01, 1e-3, 1e-3, 1e-3, 1e-3],
                          bounds=(lower, upper)).x
    if np.median(np.abs(residuals(x, wall))) >= fit_m:
        return T
    u = level(x[0])
    u = u if u @ axis >= 0 else -u
    s = (pts - x[1:4]) @ u
    lo, hi = np.percentile(s, [0.5, 99.5])
    T[:3, 3] = x[1:4] + u * (lo + hi) / 2
    x_axis = T[:3, 0] - u * (T[:3, 0] @ u)
    x_axis /= np.linalg.norm(x_axis)
    T[:3, :3] = np.c_[x_axis, np.cross(u, x_axis), u]
    return T


def upright_on_face(world_T_box: np.ndarray, within_deg: float, points_world: np.ndarray,
                    camera_xyz: np.ndarray, recentre_deg: float = 4.0,
                    face_m: float = 0.0008) -> np.ndarray:
    """world_T_box with its axis (z) turned onto the vertical, about the box's centre, where it
    is within ``within_deg`` of it (either way up): an object at rest on the table whose axis
    is nearer the table's normal than the table stands on one of its faces. NUNOCS tilted
    gear6 (a long hub) by 8-12 degrees at the cell start, every test gear standing on a face.

    A fit tilted by more than ``recentre_deg`` has its centre off across the axis as well
    (gear6: 0.6-1.2 mm): the axis is then put through the centroid of the top face (the points
    within ``face_m`` of the highest, each weighted by its pixel's footprint, the square of its
    distance to the camera). On gear6's five starts that was 0.04-0.48 mm (median 0.20) where
    NUNOCS's was 0.62-1.24; 1.5 mm of face took in the top of the wall (median 0.36). A level
    fit keeps NUNOCS's centre, which is better there (gear1, gear4: 0.04-0.32 mm against the
    face's 0.12-0.42)."""
    T = np.array(world_T_box, np.float64)
    z = T[:3, 2]
    tilt = np.degrees(np.arccos(min(1.0, abs(z[2]))))
    if tilt > within_deg:
        return T
    up = np.array([0.0, 0.0, np.sign(z[2]) or 1.0])
    T[:3, :3] = Rotation.align_vectors(up[None], z[None])[0].as_matrix() @ T[:3, :3]
    pts = np.asarray(points_world, np.float64)
    if tilt > recentre_deg and len(pts):
        top = pts[pts[:, 2] > pts[:, 2].max() - face_m]
        w = ((top - np.asarray(camera_xyz, np.float64)) ** 2).sum(axis=1)
        T[:2, 3] = (top[:, :2] * w[:, None]).sum(axis=0) / w.sum()
    return T


def segment_start(obs: Observation, background_depth: np.ndarray, masker,
                  cfg: ObserveConfig | None = None) -> tuple[Frame, Segment]:
    """The first frame without the robot's pixels, and the test object's segment in it (every
    method's first look segments the same way)."""
    cfg = cfg or ObserveConfig()
    frame = robot_free(obs, masker)
    seg = object_on_table(frame, background_depth=background_depth, cfg=cfg.segmentation,
                          max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
    return frame, seg


def estimate_start(obs: Observation, background_depth: np.ndarray, nunocs_model, masker,
                   cfg: ObserveConfig | None = None) -> StartEstimate:
    from yodo.nunocs.infer import predict

    cfg = cfg or ObserveConfig()
    frame, seg = segment_start(obs, background_depth, masker, cfg)
    pose = predict(nunocs_model, seg.points_camera)
    world_T_box = rigid(np.asarray(frame.world_T_camera) @ pose.camera_T_nunocs)
    if cfg.on_its_side:
        world_T_box = on_its_side(seg.points_world, world_T_box, pose.extents)
    if cfg.upright_within_deg is not None:
        world_T_box = upright_on_face(world_T_box, cfg.upright_within_deg, seg.points_world,
                                      np.asarray(frame.world_T_camera)[:3, 3])
    return StartEstimate(seg, pose, world_T_box)
