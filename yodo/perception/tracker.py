"""Model-free 6-DoF object tracking on gray + depth frames (paper Sec. IV-B, after BundleTrack).

The tracker never sees the object's model. It starts from a mask and an initial pose (in the
method, NUNOCS's; in tests and the bench, ground truth) and then, every frame:

0. an object not held whose pixels of the last confident fit still read the same depth (but
   where something has come in front of them) keeps its pose: fitting again would only add the
   fit's jitter, which the keyframes then take in;
1. predicts the pose: by the hand's motion from the kinematics while a hand holds the object
   (`world_T_hand`, `cell_tracking.CellTracker` gives it), else by constant velocity;
2. tracks gray-image corners of the previous frame's object pixels into this frame (pyramidal
   Lucas-Kanade, seeded with the predicted motion so an abrupt push stays inside the search
   window), lifts both ends to 3D with depth and fits the motion by RANSAC + Kabsch.
   Corners, not ORB/SIFT descriptors: the objects are 20-60 px wide with smooth albedo, where
   descriptor detectors find few repeatable keypoints but sub-pixel corner tracking works;
3. when the corners fail, or the image says their motion is worse than the prediction (the
   evidence below), re-detects the object: the previous frame's object patch, turned by a few
   angles in the image plane, matched by normalised cross-correlation around the prediction
   (an abrupt push outruns the flow, whose coarse levels lock onto the still background);
4. segments the object itself: depth pixels inside the projection of its box at the start
   pose, not matching the reference background depth, inside the object-frame box (+ margin)
   (and inside the caller's mask, if one is given). The box is the category-level bounding box
   (NUNOCS gives it with the 9D pose) or, without one, the initial cloud's, padded;
5. refines by point-to-plane ICP (Open3D, Tukey-robust, coarse to fine) of the segmented cloud
   against a model-free local model: the previous frame's cloud and the clouds of the nearest
   keyframes, all in the object frame; then drops the points that lie, at the fitted pose,
   where a keyframe saw empty space (a hand that came in since: the object, rigid, never
   moves into space it was seen not to fill) and fits again. The model never takes them in;
6. checks the fit against the whole depth image around it (`Evidence`: scene points the model
   explains, scene points in the box it does not, model points in free space). Where the ICP's
   point-to-plane information leaves a translation unconstrained (a cell seen side-on slides
   along its axis unseen), it searches along that direction with the evidence, which sees the
   part of the object a misplaced gate cut off; and it keeps the feature motion or the
   prediction instead of the fit where the evidence clearly prefers them (a finger pressed on
   a cell's end drags the ICP);
7. adds a keyframe when the view is >= 10 deg from every keyframe (pool of 15, `keyframes.py`),
   whose pose-graph optimisation corrects the current pose.

Held, fits are chosen among those near the hand's prediction, the object's pose in the hand is
filtered, the hand's prediction stands along a direction the fit leaves free, and a frame the
image cannot fit keeps the hand's prediction (after lost_patience of them, re-seeding the local
model there): a held object is never lost. Just let go of, it rests where the hand left it
unless the image shows that place empty.

It reports a confidence (the evidence's quality x the visible-points ratio) and a reason for a
poor frame. Not held, a poor frame keeps the last pose (a hidden object lies where it was); the
track is lost, without raising, when the object leaves the view, or after lost_patience poor
frames when the image shows its place empty. Lost is sticky: `start()` again to re-initialise.
Frame.segmentation is never read. `docs/tracking_in_the_cell.md` has the measurements behind
these choices.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import cv2
import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from yodo.errors import YodoError, require
from yodo.observation import Frame, Intrinsics
from yodo.perception.cloud import (PerceptionError, backproject, check_depth, estimate_normals,
                                   invert, o3d_cloud, point_to_plane_information, project,
                                   ransac_kabsch, roi_pixels, rotation_angle_deg, transform,
                                   voxel_indices, weakest_translation)
from yodo.perception.keyframes import KeyframePool

reg = o3d.pipelines.registration


@dataclass
class TrackerConfig:
    voxel_m: float = 0.0015  # ICP clouds are thinned to one point per voxel
    max_points: int = 900  # then subsampled to at most this many
    normal_radius_m: float = 0.004
    icp_distances_m: tuple[float, ...] = (0.004, 0.0015)  # coarse to fine
    recovery_distance_m: float = 0.015  # a first, coarser ICP stage when features failed
    icp_iterations: int = 12
    tukey_k_m: float = 0.002
    box_margin_m: float = 0.003  # gating margin around the object-frame box, for the fit
    # The model (previous cloud, keyframes, corners) takes only points this close to the box at
    # the fitted pose: a hand pressed against the object stays out of what is tracked.
    model_margin_m: float = 0.0015
    # Wide enough for a redetected pose a few mm off, no wider: a hand pushing the object lies
    # just beyond the object, and a wider gate lets the coarse fit lock onto it (the bench's
    # abrupt pushes: 6 to 10 mm hold them, 12 and more lose them).
    recovery_margin_m: float = 0.008
    unknown_box_pad_m: float = 0.008  # pad of a box estimated from the initial cloud
    # "cylinder": gate by the elliptic cylinder inscribed in the box about the object's z axis,
    # for categories known to be rotationally symmetric about z (gears, cells: NUNOCS's
    # symmetry); it keeps out a hand or finger touching the object that a box's corners let in.
    gate: str = "cylinder"
    # The gate's margin along the symmetry axis (cylinder gate): what lies beyond a cell's end
    # face (a tray's spring plate pressed on it) draws the fit along the axis. The cell suite's
    # last inch: 0.61 mm at 3 mm, 0.56 at 2 mm and at 1 mm, a cell turned over at 0.5 mm.
    # It caps every margin the gate is asked for along the axis, the recovery search's included.
    axial_margin_m: float = 0.002
    roi_margin_px: int = 12
    max_corners: int = 120
    corner_quality: float = 0.005
    corner_min_distance_px: int = 3
    lk_window_px: int = 21
    lk_levels: int = 4
    ransac_threshold_m: float = 0.003
    ransac_iterations: int = 150
    min_feature_inliers: int = 8
    keyframe_angle_deg: float = 10.0
    keyframe_capacity: int = 15
    keyframe_min_confidence: float = 0.6
    model_keyframes: int = 8
    model_previous: bool = True
    # Scene points where the first keyframe or one of this many nearest keyframes saw empty
    # space (relative to the object) are not the object: a rigid object's points never move
    # there. They are a hand or finger that came in since; 0 turns this off. The keyframes' depth is min-filtered over
    # carve_spread_px, which forgives a pose a pixel off at the silhouette. The tolerance is
    # finer than the gate's margin: a hand pressed on the object lies within that margin.
    carve_keyframes: int = 2
    carve_spread_px: int = 1
    carve_tol_m: float = 0.001
    # Off the background beyond 1 mm + 0.1 % of the depth: 7 sigma of the difference of two
    # frames of the cell camera's noise at 1 m. Coarser, a 6 mm gear lying flat on the table
    # reads as table (3 mm + 0.5 % kept 70 of its 600 points at the cell camera's 0.94 m).
    background_tol_m: float = 0.001
    background_tol_rel: float = 0.001
    min_points: int = 30
    lost_confidence: float = 0.3  # a frame below it is poor; lost_patience of them, lost
    redetect_radius_px: int = 40
    redetect_min_score: float = 0.5
    redetect_angles_deg: tuple[float, ...] = (-12.0, -6.0, 0.0, 6.0, 12.0)
    # Slide search along a direction the ICP leaves unconstrained (see Fit.weakness).
    slide_weakness: float = 0.01
    slide_range_m: float = 0.03
    slide_step_m: float = 0.002
    slide_min_gain: float = 0.05  # score gain over staying, per model point
    # A fit whose evidence quality reaches this needs no second opinion (no slide search, no
    # falling back to the corners' motion or the prediction).
    trusted_quality: float = 0.9
    # Corners agreeing in this number are trusted without asking the evidence.
    trusted_corners: int = 16
    free_space_tol_m: float = 0.003
    explained_m: float = 0.002  # a scene point this near the model is explained by it
    same_pose_m: float = 0.0005  # poses that place the box this alike need no comparing
    lost_patience: int = 3  # consecutive poor frames before the track may be lost
    # ... when this share of the model, at the last pose, lies in space the camera sees empty
    gone_fraction: float = 0.5
    # An object not held is still when this share of its last fitted pixels that nothing hides
    # now (at least still_min_share of those with depth) reads within still_tol_m (+ the
    # background's relative tolerance) of then.
    still_tol_m: float = 0.001
    still_agree: float = 0.97
    still_min_share: float = 0.05
    still_median_m: float = 0.0002  # and their median change stays within this
    # Held, a fit that places the object's box further than this from the hand's prediction
    # is refused (the compliance device gives 5 mm; a grasp may slip a little more).
    hand_slack_m: float = 0.008
    # Held, each fit moves the filtered pose in the hand by this share of the way to it.
    hand_gain: float = 0.3
    hand_along_slide: bool = True  # held: the hand's prediction along a fit's free direction
    # For released_frames after the hand let go, a fit that moves the object further than
    # rest_jump_m from the prediction is taken only when the image clearly prefers it
    # (slide_min_gain per point) and shows at least rest_left_share of the model, where it was
    # predicted, in space seen empty. (Not after that: a hand that shoves an object lying on
    # the table moves it 2 cm a frame, and the place it left is then often still half covered.)
    released_frames: int = 30
    uncovered_growth: float = 0.25
    rest_jump_m: float = 0.01
    rest_left_share: float = 0.1
    seed: int = 0


def validate(cfg: TrackerConfig, prefix: str = "tracker") -> None:
    k = lambda name: f"{prefix}.{name}" if prefix else name  # noqa: E731
    for name in ("voxel_m", "normal_radius_m", "recovery_distance_m", "tukey_k_m",
                 "ransac_threshold_m", "keyframe_angle_deg", "slide_weakness", "slide_range_m",
                 "slide_step_m", "free_space_tol_m", "explained_m", "same_pose_m", "carve_tol_m",
                 "still_tol_m", "still_median_m", "hand_slack_m", "rest_jump_m"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v > 0, k(name), f"must be > 0, got {v!r}")
    for name in ("box_margin_m", "recovery_margin_m", "unknown_box_pad_m", "background_tol_m",
                 "background_tol_rel", "slide_min_gain", "uncovered_growth", "axial_margin_m"):
        v = getattr(cfg, name)
        require(math.isfinite(v) and v >= 0, k(name), f"must be >= 0, got {v!r}")
    require(len(cfg.icp_distances_m) > 0 and all(d > 0 for d in cfg.icp_distances_m),
            k("icp_distances_m"), "needs at least one positive distance")
    for name in ("max_points", "icp_iterations", "max_corners", "lk_window_px", "lk_levels",
                 "trusted_corners", "redetect_radius_px",
                 "ransac_iterations", "min_feature_inliers", "keyframe_capacity",
                 "model_keyframes", "min_points", "lost_patience", "corner_min_distance_px",
                 "released_frames"):
        v = getattr(cfg, name)
        require(isinstance(v, int) and v > 0, k(name), f"must be a positive integer, got {v!r}")
    require(0 < cfg.hand_gain <= 1, k("hand_gain"), f"must be in (0, 1], got {cfg.hand_gain!r}")
    require(cfg.keyframe_capacity >= 2, k("keyframe_capacity"), "must be >= 2")
    require(cfg.gate in ("box", "cylinder"), k("gate"), f"must be 'box' or 'cylinder', got "
                                                         f"{cfg.gate!r}")
    for name in ("roi_margin_px", "carve_keyframes", "carve_spread_px"):
        v = getattr(cfg, name)
        require(isinstance(v, int) and v >= 0, k(name), f"must be an integer >= 0, got {v!r}")
    require(len(cfg.redetect_angles_deg) > 0, k("redetect_angles_deg"), "needs at least one angle")
    for name in ("corner_quality", "keyframe_min_confidence", "lost_confidence", "trusted_quality",
                 "redetect_min_score", "gone_fraction", "still_agree", "still_min_share",
                 "rest_left_share"):
        v = getattr(cfg, name)
        require(0 < v < 1, k(name), f"must be in (0, 1), got {v!r}")


def blend(Ta: np.ndarray, Tb: np.ndarray, w: float) -> np.ndarray:
    """The pose w of the way from Ta to Tb (rotation along the geodesic)."""
    out = np.eye(4)
    d = Rotation.from_matrix(Ta[:3, :3].T @ Tb[:3, :3]).as_rotvec()
    out[:3, :3] = Ta[:3, :3] @ Rotation.from_rotvec(w * d).as_matrix()
    out[:3, 3] = (1 - w) * Ta[:3, 3] + w * Tb[:3, 3]
    return out


class TrackerError(YodoError):
    """Misuse of the tracker (stepping before start); bad frames give lost tracks instead."""


@dataclass
class TrackResult:
    pose: np.ndarray  # world_T_object, 4x4
    confidence: float  # in [0, 1]
    lost: bool
    timestamp_s: float = 0.0
    points: int = 0  # segmented object points used
    feature_inliers: int = 0
    reason: str = ""  # why the track is lost or the frame poor, else ""
    mask: np.ndarray | None = field(default=None, repr=False)  # flat pixel indices used


@dataclass
class Fit:
    """An ICP result and how well it pins the translation down."""
    cam_T_obj: np.ndarray
    fitness: float  # fraction of the scene points with a model point within the ICP distance
    inliers: np.ndarray  # indices of those scene points
    # Smallest eigenvalue of the per-correspondence point-to-plane information of translation
    # (rotation eliminated), in [0, 1]: ~0 when the surface lets the object slide, e.g. a
    # cylinder along its axis with no end face in view; and that slide direction, object frame.
    weakness: float
    slide: np.ndarray


class Evidence(NamedTuple):
    """What the depth image says of the local model at one pose, in (thinned) points.

    Scene points the model explains count for it; scene points inside the object's box that it
    does not explain (a hand, or the object's own part the pose misplaced) count against, and
    so do model points in free space: in front of the surface the camera sees at their pixel,
    where the object cannot be. A gated fit (ICP) only ever sees the first two, and only inside
    its gate; this also sees what a misplaced gate cut off.
    """
    explained: int
    gated: int  # scene points inside the box at this pose
    in_free_space: int
    model: int

    @property
    def score(self) -> int:
        return 2 * self.explained - self.gated - self.in_free_space

    @property
    def quality(self) -> float:
        """In [0, 1]: the explained share of the box's points, less the model's share in free
        space. Occluders in front of the object lower neither."""
        return max(self.explained / max(self.gated, 1) - self.in_free_space / max(self.model, 1),
                   0.0)


class ImageEvidence:
    """Evidence of one frame's depth image for any pose of the local model near where it was
    gathered: call it with camera_T_object. in_box(object-frame points) -> mask is the
    object's gate."""

    def __init__(self, depth, K: Intrinsics, scene_points, model_points, in_box, *,
                 reach_m: float, explained_m: float, free_space_tol_m: float):
        self._depth, self._K, self._in_box = depth, K, in_box
        self._scene, self._model = scene_points, model_points
        self._tree = cKDTree(model_points)
        self.reach_m, self._explained_m, self._free_tol_m = reach_m, explained_m, free_space_tol_m
        self._seen: dict[bytes, Evidence] = {}  # a pose is often asked about more than once

    def __call__(self, cam_T_obj: np.ndarray) -> Evidence:
        key = cam_T_obj.tobytes()
        if key not in self._seen:
            self._seen[key] = self._judge(cam_T_obj)
        return self._seen[key]

    def _judge(self, cam_T_obj: np.ndarray) -> Evidence:
        local = transform(invert(cam_T_obj), self._scene)
        gated = local[self._in_box(local)]
        near = self._tree.query(gated, distance_upper_bound=self._explained_m)[0] < np.inf
        behind = int(in_free_space(self._depth, self._K, transform(cam_T_obj, self._model),
                                   self._free_tol_m).sum())
        return Evidence(int(near.sum()), len(gated), behind, len(self._model))


def in_free_space(depth, K: Intrinsics, pts_cam: np.ndarray, tol_m: float) -> np.ndarray:
    """Which points lie more than tol_m in front of the surface seen at their pixel (False where
    the pixel is outside the image, has no depth, or the point is behind the camera)."""
    free = np.zeros(len(pts_cam), bool)
    front = np.flatnonzero(pts_cam[:, 2] > 0.05)
    uv = np.rint(project(pts_cam[front], K)).astype(int)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < K.width) & (uv[:, 1] >= 0) & (uv[:, 1] < K.height)
    front, uv = front[ok], uv[ok]
    free[front] = depth[uv[:, 1], uv[:, 0]] > pts_cam[front, 2] + tol_m
    return free


class View(NamedTuple):
    """What a keyframe saw, to tell later which places relative to the object were empty then.

    depth is min-filtered over a few pixels (missing readings left out), so that a point a
    fraction of a pixel off the object's silhouette, where the depth jumps to the table behind,
    does not count as seen empty.
    """
    depth: np.ndarray
    K: Intrinsics
    cam_T_obj: np.ndarray  # at insertion, before any pose-graph correction

    @classmethod
    def of(cls, depth, K: Intrinsics, cam_T_obj, spread_px: int):
        d = np.where(depth > 0, depth, np.float32(np.inf)).astype(np.float32)
        d = cv2.erode(d, np.ones((2 * spread_px + 1,) * 2, np.uint8))
        return cls(np.where(np.isfinite(d), d, np.float32(0)), K, cam_T_obj.copy())


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


class Tracker:
    """Synchronous tracker: `start()` once, then `step(frame)` per frame."""

    def __init__(self, cfg: TrackerConfig | None = None, *, background_depth=None):
        self.cfg = cfg or TrackerConfig()
        validate(self.cfg)
        self.background_depth = None if background_depth is None else np.asarray(
            background_depth, np.float32)
        self._started = False
        self._rng = np.random.default_rng(self.cfg.seed)
        self._icp_fine = reg.TransformationEstimationPointToPlane(
            reg.TukeyLoss(k=self.cfg.tukey_k_m))

    # -- public ---------------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        return self._started

    @property
    def keyframes(self) -> KeyframePool:
        return self._pool

    def start(self, frame: Frame, mask, world_T_object, *, bounds=None) -> TrackResult:
        """Initialise on frame from the object's mask ((H, W) bool) and pose (4x4).

        bounds: ((3,), (3,)) object-frame box lo, hi (e.g. NUNOCS's category-level box), or None
        to take the initial cloud's box padded by unknown_box_pad_m. Raises PerceptionError when
        the mask leaves no object points: there is nothing to track.
        """
        cfg = self.cfg
        K = frame.intrinsics
        depth = check_depth(frame.depth, K)
        m = np.asarray(mask, bool)
        if m.shape != (K.height, K.width):
            raise PerceptionError(f"mask shape {m.shape} does not match the image "
                                  f"({K.height}, {K.width})")
        pts_cam, pix = backproject(depth, K, np.flatnonzero(m.reshape(-1)))
        if len(pts_cam) < cfg.min_points:
            raise PerceptionError(f"the initial mask holds {len(pts_cam)} points with depth; "
                                  f"tracking needs at least {cfg.min_points}")
        world_T_object = np.asarray(world_T_object, np.float64)
        if world_T_object.shape != (4, 4) or not np.isfinite(world_T_object).all():
            raise PerceptionError("initial pose must be a finite 4x4 matrix")
        cam_T_obj = invert(frame.world_T_camera) @ world_T_object
        pts_obj = transform(invert(cam_T_obj), pts_cam)
        if bounds is None:
            lo, hi = pts_obj.min(0) - cfg.unknown_box_pad_m, pts_obj.max(0) + cfg.unknown_box_pad_m
        else:
            lo, hi = (np.asarray(b, np.float64).reshape(3) for b in bounds)
        self._lo, self._hi = lo, hi
        self._pool = KeyframePool(min_angle_deg=cfg.keyframe_angle_deg,
                                  capacity=cfg.keyframe_capacity,
                                  icp_distance_m=cfg.icp_distances_m[-1] * 2)
        self._pose = world_T_object.copy()
        self._velocity = np.eye(4)
        self._hand = None
        self._hand_T_obj = None  # held: the filtered pose of the object in the hand
        self._since_held = 10 ** 9  # frames since the hand last held the object
        self._let_go_at = None  # world_T_object where the hand last let go of it
        self._index = 0
        self._poor = 0
        self._lost, self._reason = False, ""
        self._started = True
        pts_cam, pix = self._thin(pts_cam, pix)
        self._ref_points = len(pts_cam)
        self._remember(frame, depth, pts_cam, pix, cam_T_obj, confidence=1.0)
        return self._result(frame, 1.0, len(pts_cam), 0, pix)

    def predict(self, world_T_hand=None) -> np.ndarray:
        """Where the object is expected in the next frame (world_T_object): carried by the hand
        that holds it (world_T_hand: its pose from the kinematics this frame, or None when the
        object is not held), else by constant velocity."""
        if not self._started:
            raise TrackerError("predict() before start()")
        if world_T_hand is not None and self._hand is not None:
            return np.asarray(world_T_hand, np.float64) @ invert(self._hand) @ self._pose
        return self._velocity @ self._pose

    def image_roi(self, frame: Frame, world_T_object, margin_m: float):
        """Pixel rectangle (u0, v0, u1, v1) of the object's box at a pose, padded by margin_m,
        or None out of view: where a step may look (for a caller's mask)."""
        cam_T_obj = invert(np.asarray(frame.world_T_camera, np.float64)) @ world_T_object
        return self._roi(frame.intrinsics, cam_T_obj, margin_m)

    def step(self, frame: Frame, mask=None, *, world_T_hand=None) -> TrackResult:
        """Track into the next frame.

        mask: optional (H, W) bool the object must lie in (e.g. not the robot's own pixels).
        world_T_hand: the pose, from the kinematics, of the hand that holds the object, or None
        while it is not held. While held, the hand's motion predicts the object's, and a frame
        the image cannot fit keeps the hand's prediction instead of losing the track.
        """
        if not self._started:
            raise TrackerError("step() before start()")
        if self._lost:
            return self._result(frame, 0.0, 0, 0, None)
        cfg = self.cfg
        self._index += 1
        K = frame.intrinsics
        held = world_T_hand is not None
        self._mask = mask
        if held:
            self._since_held = 0
        else:
            if self._since_held == 0:
                self._let_go_at = self._pose.copy()
            self._hand_T_obj = None
            self._since_held += 1
        world_T_pred = self.predict(world_T_hand)
        if held:
            world_T_hand = np.asarray(world_T_hand, np.float64).copy()
        self._hand = world_T_hand
        try:
            depth = check_depth(frame.depth, K)
        except PerceptionError as e:
            return self._poor_frame(frame, str(e), world_T_pred, held, None, None)
        cam_T_world = invert(np.asarray(frame.world_T_camera, np.float64))
        if not held and self._still(depth, frame.world_T_camera) and \
                not self._uncovered(depth, K, cam_T_world):
            # Nothing the image shows of the object has moved since the last fitted frame: it
            # lies where it was. Fitting again would only add the fit's own jitter, which the
            # keyframes then take in (a small gear drifted 6 mm and 10 degrees under a
            # hovering arm, its fit quality perfect throughout).
            self._poor, self._velocity = 0, np.eye(4)
            pix, _, confidence, points, _ = self._still_ref
            return self._result(frame, confidence, points, 0, pix)
        cam_T_pred = cam_T_world @ world_T_pred
        roi = self._roi(K, cam_T_pred, cfg.recovery_margin_m)
        if roi is None:
            return self._left_view(frame, world_T_pred, held)
        # The evidence looks as far as a recovering fit may move the object; a re-detection or
        # a slide search, which may move it further, ask for a wider look.
        evidence = self._evidence(depth, K, mask, cam_T_pred, cfg.recovery_margin_m)
        if evidence is None:
            return self._left_view(frame, world_T_pred, held)
        starts, cam_T_feat, inliers, evidence = self._starts(frame, depth, mask, cam_T_pred, roi,
                                                             evidence, held)
        fits = [self._register(depth, K, mask, T, recovering) for T, recovering in starts]
        if all(isinstance(f, str) for f in fits):
            return self._poor_frame(frame, fits[0], world_T_pred, held, depth, cam_T_world)
        fits = [f for f in fits if not isinstance(f, str)]
        if held:
            # Held, the object cannot be far from where the hand took it: a cell seen side-on
            # slid 45 mm along its axis in one fit while carried, its points all its own, and
            # corners that agreed on a wrong motion start a fit far off.
            near = [f for f in fits if self._apart(f[3].cam_T_obj, cam_T_pred) <= cfg.hand_slack_m]
            if not near:
                far = min(self._apart(f[3].cam_T_obj, cam_T_pred) for f in fits)
                return self._poor_frame(frame, f"fit {1e3 * far:.0f} mm from the hand's "
                                        f"prediction", world_T_pred, held, depth, cam_T_world,
                                        inliers=inliers)
            fits = near
        pts_cam, pix, fit_pix, fit = fits[0] if len(fits) == 1 else \
            max(fits, key=lambda f: evidence(f[3].cam_T_obj).score)
        # A slide the surface leaves free shows as the model overhanging free space, or the box
        # missing object points it cut off.
        if held and fit.weakness < cfg.slide_weakness and cfg.hand_along_slide:
            # Held, along a direction the surface leaves free (a cell side-on, its ends hidden
            # by the fingers), the hand knows better than the image: keep its prediction there.
            D = invert(cam_T_pred) @ fit.cam_T_obj
            D[:3, 3] -= float(D[:3, 3] @ fit.slide) * fit.slide
            fit = replace(fit, cam_T_obj=cam_T_pred @ D)
        elif fit.weakness < cfg.slide_weakness and \
                evidence(fit.cam_T_obj).quality < cfg.trusted_quality:
            if evidence.reach_m < cfg.slide_range_m:
                wide = self._evidence(depth, K, mask, cam_T_pred, cfg.slide_range_m)
                evidence = wide or evidence
            start = self._search_slide(evidence, fit.cam_T_obj, fit.slide)
            if start is not None:
                again = self._register(depth, K, mask, start, False)
                if not isinstance(again, str) and \
                        evidence(again[3].cam_T_obj).score > evidence(fit.cam_T_obj).score:
                    pts_cam, pix, fit_pix, fit = again
        cam_T_obj = fit.cam_T_obj
        found = evidence(cam_T_obj)
        # ICP follows what its gate holds: a finger pressed on a cell's end drags it along the
        # axis. Keep the feature motion or the prediction where the image says so.
        for other in (cam_T_feat, cam_T_pred):
            if held and self._apart(other, cam_T_pred) > cfg.hand_slack_m:
                continue
            if found.quality < cfg.trusted_quality and self._beats(evidence, other, cam_T_obj):
                cam_T_obj, found = other, evidence(other)
        jump = self._apart(cam_T_obj, cam_T_pred)
        if held and jump > cfg.hand_slack_m:
            return self._poor_frame(frame, f"fit {1e3 * jump:.0f} mm from the hand's prediction",
                                    world_T_pred, held, depth, cam_T_world, inliers=inliers)
        # Measured from where the hand let go, not from the last frame: a cell let go upright
        # on its platform sank 15 mm down its axis in two fits of 7 mm each as the hand drew
        # back (battery8 standing).
        if not held and self._since_held <= cfg.released_frames and \
                self._apart(cam_T_obj, cam_T_world @ self._let_go_at) > cfg.rest_jump_m:
            stay = evidence(cam_T_pred)
            if stay.in_free_space < cfg.rest_left_share * stay.model or \
                    not self._beats(evidence, cam_T_obj, cam_T_pred):
                # Just let go of, the object rests where the hand left it unless the image
                # shows that place empty (it fell over). A fit far off slid along a direction
                # the surface leaves free: a cell let go on its platform, seen side-on, slid 20
                # to 40 mm down its axis into the platform's shadow as the hand drew back.
                cam_T_obj, found = cam_T_pred, stay
        if cam_T_obj is not fit.cam_T_obj:
            roi = self._roi(K, cam_T_obj, cfg.box_margin_m)
            if roi is None:
                return self._left_view(frame, world_T_pred, held)
            pts_cam, pix = self._segment(depth, K, cam_T_obj, roi, cfg.box_margin_m, mask)
            fit_pix = pix
        visible = min(1.0, len(pts_cam) / (0.5 * self._ref_points))
        confidence = float(np.clip(found.quality * visible, 0.0, 1.0))
        if confidence < cfg.lost_confidence or len(pts_cam) < cfg.min_points:
            return self._poor_frame(frame, f"poor fit (confidence {confidence:.2f})",
                                    world_T_pred, held, depth, cam_T_world,
                                    confidence=confidence, points=len(pts_cam),
                                    inliers=inliers, pix=pix)
        self._poor = 0
        world_T_obj = invert(cam_T_world) @ cam_T_obj
        if held:
            # In the hand, the object's pose relative to it changes only slowly (the compliance
            # device, a slip): filter that, not the image's jitter of each fit.
            hand_T_obj = invert(world_T_hand) @ world_T_obj
            if self._hand_T_obj is not None:
                hand_T_obj = blend(self._hand_T_obj, hand_T_obj, cfg.hand_gain)
            self._hand_T_obj = hand_T_obj
            world_T_obj = world_T_hand @ hand_T_obj
            cam_T_obj = cam_T_world @ world_T_obj
        self._velocity = world_T_obj @ invert(self._pose)
        self._pose = world_T_obj
        self._remember(frame, depth, pts_cam, pix, cam_T_obj, confidence, fit_pix)
        return self._result(frame, confidence, len(pts_cam), inliers, pix)

    # -- steps ----------------------------------------------------------------------------------
    def _poor_frame(self, frame, reason, world_T_pred, held, depth, cam_T_world, *,
                    confidence=0.0, points=0, inliers=0, pix=None) -> TrackResult:
        """A frame the image could not fit: what the pose is, and whether the track is lost.

        Held, the object goes where the hand takes it: the track re-localises from there next
        frame, and is never lost while the hand holds it. Not held, the object is taken to
        rest where it was last seen (an arm hovering over it hides it); the track is lost after
        lost_patience such frames only when the image shows it gone from there: most of the
        model in space seen empty. A hidden object's model lies behind what hides it.
        """
        cfg = self.cfg
        self._poor += 1
        if held:
            self._pose = world_T_pred
            self._velocity = np.eye(4)
            if depth is not None and self._poor >= cfg.lost_patience:
                # The view has outgrown the local model (a cell turned upright in the hand shows
                # an end and a side it never showed lying): take the object's points where the
                # hand has it as the model to fit the next frames to.
                cam_T_obj = cam_T_world @ world_T_pred
                roi = self._roi(frame.intrinsics, cam_T_obj, cfg.box_margin_m)
                if roi is not None:
                    pts, pix = self._segment(depth, frame.intrinsics, cam_T_obj, roi,
                                             cfg.box_margin_m, self._mask)
                    if len(pts) >= cfg.min_points:
                        self._remember(frame, depth, pts, pix, cam_T_obj, 0.0)
                        points = len(pts)
            return self._result(frame, confidence, points, inliers, pix,
                                reason=f"{reason}: pose from the hand")
        self._velocity = np.eye(4)  # keep the last pose, not a bad fit; coast without velocity
        if self._poor >= cfg.lost_patience:
            if depth is None:
                return self._lose(frame, f"{reason}, {self._poor} frames")
            cam_T_obj = cam_T_world @ self._pose
            if self._roi(frame.intrinsics, cam_T_obj, 0.0) is None:
                return self._lose(frame, "object outside the view")
            model = transform(cam_T_obj, np.asarray(self._model(cam_T_obj).points))
            gone = in_free_space(depth, frame.intrinsics, model, cfg.free_space_tol_m).mean()
            if gone > cfg.gone_fraction:
                return self._lose(frame, f"{reason} for {self._poor} frames and "
                                         f"{100 * gone:.0f} % of the object's place seen empty")
        return self._result(frame, confidence, points, inliers, pix, reason=reason)

    def _still(self, depth, world_T_camera) -> bool:
        """Whether, seen from the same camera pose, the object's pixels of the last fitted
        frame still read the same depth, but where something has come in front of them (an arm
        passing over hides, not moves)."""
        cfg = self.cfg
        pix, ref, confidence, _, camera = self._still_ref
        # Only a confident fit is worth keeping: a doubtful one is fitted again.
        if confidence < cfg.keyframe_min_confidence or \
                not np.allclose(camera, world_T_camera, rtol=0.0, atol=1e-9):
            return False
        now = depth.reshape(-1)[pix]
        seen = (now > 0) & (ref > 0)
        tol = cfg.still_tol_m + cfg.background_tol_rel * ref
        unhidden = seen & (now > ref - tol)
        if unhidden.sum() < max(cfg.min_points, cfg.still_min_share * seen.sum()):
            return False
        diff = (now - ref)[unhidden]
        # The median too: a gear let go 1 mm above its seat drops less than the per-pixel
        # tolerance, but all its pixels move together.
        return bool(np.mean(np.abs(diff) < tol[unhidden]) >= cfg.still_agree
                    and abs(float(np.median(diff))) < cfg.still_median_m)

    def _uncovered(self, depth, K, cam_T_world) -> bool:
        """Just let go of, whether the hand drawing back has uncovered more of the object than
        its last fit saw: a still object is fitted again then, on the fuller view."""
        cfg = self.cfg
        if self._since_held > cfg.released_frames or cfg.uncovered_growth <= 0:
            return False
        cam_T_obj = cam_T_world @ self._pose
        roi = self._roi(K, cam_T_obj, cfg.box_margin_m)
        if roi is None:
            return False
        pts, _ = self._segment(depth, K, cam_T_obj, roi, cfg.box_margin_m, self._mask)
        return len(pts) > (1.0 + cfg.uncovered_growth) * self._still_ref[3]

    def _left_view(self, frame, world_T_pred, held) -> TrackResult:
        """Out of view: lost, unless the hand holds it (it comes back where the hand brings it)."""
        if held:
            return self._poor_frame(frame, "object outside the view", world_T_pred, True, None,
                                    None)
        return self._lose(frame, "object outside the view")

    def _lose(self, frame: Frame, reason: str) -> TrackResult:
        self._lost, self._reason = True, reason
        return self._result(frame, 0.0, 0, 0, None)

    def _result(self, frame, confidence, points, inliers, pix, reason="") -> TrackResult:
        return TrackResult(self._pose.copy(), float(confidence), self._lost,
                           float(frame.timestamp_s), int(points), int(inliers),
                           self._reason if self._lost else reason, pix)

    def _roi(self, K: Intrinsics, cam_T_obj: np.ndarray, margin: float):
        """Pixel rectangle (u0, v0, u1, v1) of the padded box, or None if out of view."""
        c = transform(cam_T_obj, _box_corners(self._lo - margin, self._hi + margin))
        if c[:, 2].max() <= 0.05:
            return None
        c = c[c[:, 2] > 0.05]
        uv = project(c, K)
        p = self.cfg.roi_margin_px
        u0, v0 = np.floor(uv.min(0)).astype(int) - p
        u1, v1 = np.ceil(uv.max(0)).astype(int) + p
        # Out of view when the box's own projection (without the pad) misses the image.
        if u1 - p < 0 or v1 - p < 0 or u0 + p > K.width - 1 or v0 + p > K.height - 1:
            return None
        centre = transform(cam_T_obj, ((self._lo + self._hi) / 2)[None])[0]
        cu, cv = project(centre[None], K)[0] if centre[2] > 0 else (-1.0, -1.0)
        if not (0 <= cu <= K.width - 1 and 0 <= cv <= K.height - 1):
            return None  # the object's centre has left the image: it is leaving the view
        return (max(u0, 0), max(v0, 0), min(u1, K.width - 1), min(v1, K.height - 1))

    def _features(self, gray, depth, K, cam_T_pred, roi):
        """Feature-tracked motion: (camera_T_object, inlier count); the prediction on failure."""
        cfg = self.cfg
        if self._corners is None or len(self._corners[0]) < cfg.min_feature_inliers:
            return cam_T_pred, 0
        prev_uv, X_obj = self._corners
        guess = project(transform(cam_T_pred, X_obj), K)
        # One crop holding both the previous corners and the predicted ones: small pyramids.
        pad = cfg.lk_window_px * (2 ** cfg.lk_levels)
        lo = np.minimum(prev_uv.min(0), guess.min(0)) - pad
        hi = np.maximum(prev_uv.max(0), guess.max(0)) + pad
        u0, v0 = int(max(0, min(lo[0], roi[0]))), int(max(0, min(lo[1], roi[1])))
        u1 = int(min(K.width - 1, max(hi[0], roi[2])))
        v1 = int(min(K.height - 1, max(hi[1], roi[3])))
        off = np.array([u0, v0], np.float32)
        prev = self._gray[v0:v1 + 1, u0:u1 + 1]
        cur = np.asarray(gray, np.uint8)[v0:v1 + 1, u0:u1 + 1]
        p0 = (prev_uv - off).astype(np.float32).reshape(-1, 1, 2)
        p1 = (guess - off).astype(np.float32).reshape(-1, 1, 2)
        p1, status, _ = cv2.calcOpticalFlowPyrLK(
            prev, cur, p0, p1, winSize=(cfg.lk_window_px, cfg.lk_window_px),
            maxLevel=cfg.lk_levels, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.03))
        uv = p1.reshape(-1, 2) + off
        ok = status.reshape(-1).astype(bool)
        ok &= (uv[:, 0] >= 0) & (uv[:, 0] <= K.width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= K.height - 1)
        if ok.sum() < cfg.min_feature_inliers:
            return cam_T_pred, 0
        uv, X = uv[ok], X_obj[ok]
        ui, vi = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
        z = depth[vi, ui].astype(np.float64)
        has = z > 0
        if has.sum() < cfg.min_feature_inliers:
            return cam_T_pred, 0
        uv, X, z = uv[has], X[has], z[has]
        Y = np.stack([(uv[:, 0] - K.cx) / K.fx * z, (uv[:, 1] - K.cy) / K.fy * z, z], 1)
        T, inl = ransac_kabsch(X, Y, threshold_m=cfg.ransac_threshold_m,
                               iterations=cfg.ransac_iterations, rng=self._rng,
                               min_inliers=cfg.min_feature_inliers)
        if T is None:
            return cam_T_pred, 0
        return T, int(inl.sum())

    def _starts(self, frame, depth, mask, cam_T_pred, roi, evidence, held=False):
        """Where to fit from: ([(camera_T_object, recovering)], the corners' pose or else the
        re-detected one or the prediction, corner inliers, the evidence (widened where a
        re-detection may have moved the object further))."""
        cfg = self.cfg
        K = frame.intrinsics
        cam_T_feat, inliers = self._features(frame.gray, depth, K, cam_T_pred, roi)
        starts = [(cam_T_feat, False)]
        if held:
            # The hand's prediction beats any re-detection: fit from it, closely and widely,
            # and from the corners' motion where they agree.
            if inliers < cfg.min_feature_inliers:
                return [(cam_T_pred, False), (cam_T_pred, True)], cam_T_pred, 0, evidence
            return starts + [(cam_T_pred, False)], cam_T_feat, inliers, evidence
        if inliers < cfg.min_feature_inliers or (inliers < cfg.trusted_corners and
                                                 self._beats(evidence, cam_T_pred, cam_T_feat)):
            # An abrupt push outran the flow (its coarse levels lock onto the still background
            # around a small object), or a few corners agreed on a wrong motion: find the
            # object's appearance again and track from there.
            starts = [(cam_T_pred, True)]
            cam_T_seen = self._redetect(frame.gray, K, cam_T_pred)
            if cam_T_seen is not None:
                wide = self._evidence(depth, K, mask, cam_T_pred, cfg.slide_range_m)
                evidence = wide or evidence
                cam_T_feat, inliers = self._features(frame.gray, depth, K, cam_T_seen, roi)
                if inliers >= cfg.min_feature_inliers and \
                        not self._beats(evidence, cam_T_seen, cam_T_feat):
                    starts = [(cam_T_feat, False)]
                else:  # the appearance is only roughly placed: fit from it closely and widely
                    inliers = 0
                    cam_T_feat = cam_T_seen
                    # ... and from the prediction: a patch half hidden by a finger can match
                    # best on the finger, while the object lies where it was.
                    starts = [(cam_T_seen, False), (cam_T_seen, True), (cam_T_pred, True)]
            else:
                inliers, cam_T_feat = 0, cam_T_pred
        return starts, cam_T_feat, inliers, evidence

    def _redetect(self, gray, K, cam_T_pred):
        """The prediction moved to where the previous frame's object patch, turned in the image
        plane by one of a few angles, matches best (normalised cross-correlation over the
        object's own pixels): shifted across the line of sight and turned about it; or None."""
        cfg = self.cfg
        if self._patch is None:
            return None
        patch, patch_mask = self._patch
        half = patch.shape[0] // 2
        centre = transform(cam_T_pred, self._prev_points).mean(0)
        if centre[2] <= 0.05:
            return None
        cu, cv = np.rint(project(centre[None], K)[0]).astype(int)
        reach = half + cfg.redetect_radius_px
        if cu - reach < 0 or cv - reach < 0 or cu + reach >= K.width or cv + reach >= K.height:
            return None
        window = np.asarray(gray, np.uint8)[cv - reach:cv + reach + 1, cu - reach:cu + reach + 1]
        best = (-np.inf, 0.0, (0, 0))
        for angle in cfg.redetect_angles_deg:
            turn = cv2.getRotationMatrix2D((half, half), angle, 1.0)
            size = patch.shape[::-1]
            score = cv2.matchTemplate(window, cv2.warpAffine(patch, turn, size),
                                      cv2.TM_CCOEFF_NORMED,
                                      mask=cv2.warpAffine(patch_mask, turn, size,
                                                          flags=cv2.INTER_NEAREST))
            score[~np.isfinite(score)] = -1.0
            _, top, _, at = cv2.minMaxLoc(score)
            if top > best[0]:
                best = (top, angle, at)
        top, angle, (bu, bv) = best
        if top < cfg.redetect_min_score:
            return None
        u, v = cu + bu - cfg.redetect_radius_px, cv + bv - cfg.redetect_radius_px
        seen = np.array([(u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0]) * centre[2]
        # Counter-clockwise on screen (y down) is a negative turn about the viewing ray.
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_rotvec(-np.radians(angle) * seen / np.linalg.norm(seen)
                                            ).as_matrix()
        turn[:3, 3] = seen - turn[:3, :3] @ centre
        return turn @ cam_T_pred

    def _segment(self, depth, K, cam_T_obj, roi, margin, mask):
        """The object's own points: in the box's projection, off the background, in the box."""
        pts, pix = self._foreground(depth, K, roi, mask)
        inside = self._inside(transform(invert(cam_T_obj), pts), margin)
        return self._thin(pts[inside], pix[inside])

    def _foreground(self, depth, K, roi, mask):
        """Camera-frame points of the roi's pixels in the caller's mask and off the background."""
        cfg = self.cfg
        pix = roi_pixels(K, *roi)
        if mask is not None:
            m = np.asarray(mask, bool).reshape(-1)
            if m.size != K.width * K.height:
                raise PerceptionError(f"mask has {m.size} pixels, the image "
                                      f"{K.width * K.height}")
            pix = pix[m[pix]]
        if self.background_depth is not None:
            ref = self.background_depth.reshape(-1)[pix]
            d = depth.reshape(-1)[pix]
            bg = (ref > 0) & (np.abs(d - ref) < cfg.background_tol_m + cfg.background_tol_rel * ref)
            pix = pix[~bg]
        return backproject(depth, K, pix)

    def _inside(self, local: np.ndarray, margin: float) -> np.ndarray:
        pad = np.full(3, margin)
        if self.cfg.gate == "cylinder":
            pad[2] = min(margin, self.cfg.axial_margin_m)
        inside = np.all((local >= self._lo - pad) & (local <= self._hi + pad), axis=1)
        if self.cfg.gate == "cylinder":
            c = (self._lo[:2] + self._hi[:2]) / 2
            r = (self._hi[:2] - self._lo[:2]) / 2 + margin
            inside &= np.sum(np.square((local[:, :2] - c) / r), axis=1) <= 1.0
        return inside

    def _carved(self, local: np.ndarray, cam_T_obj: np.ndarray) -> np.ndarray:
        """Which object-frame scene points lie where a keyframe saw empty space, at this pose.

        Only meaningful at a fitted pose: at a wrong one the object's own points land there.
        """
        out = np.zeros(len(local), bool)
        if self.cfg.carve_keyframes == 0 or not len(self._pool):
            return out
        # The first keyframe too: its view came with the caller's mask, before any hand did.
        views = self._pool.nearest(cam_T_obj[:3, :3], self.cfg.carve_keyframes)
        first = self._pool.keyframes[0]
        for kf in views + [first] * (first not in views):
            v = kf.view
            seen = transform(v.cam_T_obj @ invert(kf.correction), local)
            out |= in_free_space(v.depth, v.K, seen, self.cfg.carve_tol_m)
        return out

    def _thin(self, pts, pix):
        cfg = self.cfg
        keep = voxel_indices(pts, cfg.voxel_m)
        if keep.size > cfg.max_points:
            keep = np.sort(self._rng.choice(keep, cfg.max_points, replace=False))
        return pts[keep], pix[keep]

    def _model(self, cam_T_obj):
        """The local model, object frame: the previous frame plus the nearest keyframes (built
        once per frame and set of keyframes: every fit and the evidence ask for it)."""
        nearest = self._pool.nearest(cam_T_obj[:3, :3], self.cfg.model_keyframes)
        keys = tuple(kf.key for kf in nearest)
        if keys not in self._models:
            parts = [(kf.points, kf.normals) for kf in nearest]
            if self.cfg.model_previous or not parts:
                parts.append((self._prev_points, self._prev_normals))
            self._models[keys] = o3d_cloud(np.concatenate([p for p, _ in parts]),
                                           np.concatenate([n for _, n in parts]))
        return self._models[keys]

    def _register(self, depth, K, mask, cam_T_init, recovering):
        """Segment at cam_T_init and fit by ICP: (points, pixels, pixels the fit explained, Fit),
        or why the object could not be found. Recovering: no feature motion, so a wider gate
        and a coarser first ICP stage."""
        cfg = self.cfg
        margin = cfg.recovery_margin_m if recovering else cfg.box_margin_m
        roi = self._roi(K, cam_T_init, margin)
        if roi is None:
            return "object outside the view"
        pts_cam, pix = self._segment(depth, K, cam_T_init, roi, margin, mask)
        if len(pts_cam) < cfg.min_points:
            return f"only {len(pts_cam)} object points in view"
        fit = self._icp(pts_cam, cam_T_init, recovering)
        fit_pix = pix[fit.inliers]
        if recovering:  # the coarse gate let in whatever was near: re-gate at the fit
            pts_cam, pix = self._segment(depth, K, fit.cam_T_obj, roi, cfg.box_margin_m, mask)
            if len(pts_cam) < cfg.min_points:
                return f"only {len(pts_cam)} object points in view"
            fit_pix = pix
        # A hand come in since the keyframes, where they saw empty space, drags the fit its
        # way: fit again without it.
        keep = ~self._carved(transform(invert(fit.cam_T_obj), pts_cam), fit.cam_T_obj)
        if not keep.all() and keep.sum() >= cfg.min_points:
            pts_cam, pix = pts_cam[keep], pix[keep]
            fit = self._icp(pts_cam, fit.cam_T_obj, False, refine=True)
            fit_pix = pix[fit.inliers]
        return pts_cam, pix, fit_pix, fit

    def _apart(self, Ta: np.ndarray, Tb: np.ndarray) -> float:
        """A bound on how far apart the two poses place a point of the object's box (m); with
        the cylinder gate, modulo a turn about the object's z axis, which it declares symmetric
        (a cell's spin is unobservable, and ICP turns it freely)."""
        D = invert(Ta) @ Tb
        if self.cfg.gate != "cylinder":
            reach = np.abs(np.stack([self._lo, self._hi])).max(0)
            return float(np.linalg.norm(D[:3, 3]) + np.linalg.norm(reach)
                         * math.radians(rotation_angle_deg(D[:3, :3])))
        c = (self._lo[:2] + self._hi[:2]) / 2
        ends = np.array([[c[0], c[1], self._lo[2]], [c[0], c[1], self._hi[2]]])
        shift = np.linalg.norm(ends @ D[:3, :3].T + D[:3, 3] - ends, axis=1).max()
        tilt = math.acos(float(np.clip(D[2, 2], -1.0, 1.0)))
        return float(shift + np.linalg.norm((self._hi[:2] - self._lo[:2]) / 2) * tilt)

    def _close(self, Ta: np.ndarray, Tb: np.ndarray) -> bool:
        """Whether the two poses place every point of the object's box within same_pose_m."""
        return self._apart(Ta, Tb) < self.cfg.same_pose_m

    def _beats(self, evidence, cam_T_a: np.ndarray, cam_T_b: np.ndarray) -> bool:
        """Whether the image clearly prefers pose a to pose b (by slide_min_gain per point)."""
        if self._close(cam_T_a, cam_T_b):
            return False
        a, b = evidence(cam_T_a), evidence(cam_T_b)
        return a.score > b.score + self.cfg.slide_min_gain * a.model

    def _evidence(self, depth, K, mask, cam_T_ref, reach_m):
        """What the depth image within reach_m of the object's box at cam_T_ref says of poses
        (an ImageEvidence), or None when that is out of view."""
        cfg = self.cfg
        roi = self._roi(K, cam_T_ref, reach_m)
        if roi is None:
            return None
        pts, _ = self._foreground(depth, K, roi, mask)
        pts = pts[voxel_indices(pts, cfg.voxel_m)]
        pts = pts[self._inside(transform(invert(cam_T_ref), pts), reach_m)]
        model = np.asarray(self._model(cam_T_ref).points)
        model = model[voxel_indices(model, cfg.voxel_m)]  # keyframes overlap the last frame
        return ImageEvidence(depth, K, pts, model, lambda p: self._inside(p, cfg.box_margin_m),
                             reach_m=reach_m, explained_m=cfg.explained_m,
                             free_space_tol_m=cfg.free_space_tol_m)

    def _search_slide(self, evidence, cam_T_obj, slide):
        """A better start along the fit's unconstrained direction, or None.

        ICP cannot see a slide that the surface leaves free (a cell pushed end-on), and its
        gate, set at the old pose, cuts off the part of the object that slid out. The evidence
        score gates anew at each offset along the direction: the object's end is where
        explained points and free space trade off.
        """
        cfg = self.cfg
        offsets = np.arange(-cfg.slide_range_m, cfg.slide_range_m + 1e-9, cfg.slide_step_m)
        shifted = np.repeat(cam_T_obj[None], len(offsets), axis=0)
        shifted[:, :3, 3] += (offsets[:, None] * slide) @ cam_T_obj[:3, :3].T
        found = [evidence(T) for T in shifted]
        scores = np.array([e.score for e in found])
        zero = int(np.argmin(np.abs(offsets)))
        # Among offsets that clearly beat staying, the nearest: a flat score means no evidence.
        better = np.flatnonzero(scores >= scores[zero] + cfg.slide_min_gain * found[zero].model)
        if better.size == 0:
            return None
        near = np.abs(offsets - offsets[better[np.argmin(np.abs(offsets[better]))]])
        return shifted[int(np.argmax(np.where(near <= 2 * cfg.slide_step_m, scores, -np.inf)))]

    def _icp(self, pts_cam, cam_T_init, recovering, refine=False):
        """Fit coarse to fine (from further when recovering); refine: from a fit, the finest
        stage only."""
        cfg = self.cfg
        src = o3d_cloud(transform(invert(cam_T_init), pts_cam))
        target = self._model(cam_T_init)
        C = np.eye(4)
        stages = ((cfg.recovery_distance_m,) if recovering else ()) + tuple(cfg.icp_distances_m)
        stages = stages[-1:] if refine else stages
        criteria = reg.ICPConvergenceCriteria(max_iteration=cfg.icp_iterations)
        res = None
        for d in stages:
            # Tukey's k tracks the stage: a coarse stage must not zero out its own residuals.
            est = self._icp_fine if d <= 2 * cfg.tukey_k_m else \
                reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=d / 2))
            res = reg.registration_icp(src, target, d, C, est, criteria)
            C = np.asarray(res.transformation)
        pairs = np.asarray(res.correspondence_set).reshape(-1, 2)
        weakness, slide = 0.0, np.zeros(3)
        if len(pairs):
            info = point_to_plane_information(transform(C, np.asarray(src.points)[pairs[:, 0]]),
                                              np.asarray(target.normals)[pairs[:, 1]])
            weakness, slide = weakest_translation(info / len(pairs))
        return Fit(cam_T_init @ invert(C), float(res.fitness), pairs[:, 0], weakness, slide)

    def _remember(self, frame, depth, pts_cam, pix, cam_T_obj, confidence, fit_pix=None):
        """Keep this frame as the previous one; make it a keyframe if its view is new.

        fit_pix: the pixels whose points the fit explained; corners come only from those, so a
        hand or finger next to the object, moving its own way, never lends the flow a corner.
        """
        cfg = self.cfg
        K = frame.intrinsics
        obj_T_cam = invert(cam_T_obj)
        local = transform(obj_T_cam, pts_cam)
        strict = self._inside(local, cfg.model_margin_m) & ~self._carved(local, cam_T_obj)
        if strict.sum() >= cfg.min_points:
            if fit_pix is not None:
                fit_pix = np.setdiff1d(fit_pix, pix[~strict], assume_unique=True)
            pts_cam, pix = pts_cam[strict], pix[strict]
        normals_cam = estimate_normals(pts_cam, cfg.normal_radius_m, towards=np.zeros(3))
        self._prev_points = transform(obj_T_cam, pts_cam)
        self._prev_normals = normals_cam @ obj_T_cam[:3, :3].T
        if self._pool.wants(cam_T_obj[:3, :3]) and confidence >= cfg.keyframe_min_confidence:
            A = self._pool.add(self._index, cam_T_obj[:3, :3], self._prev_points,
                               self._prev_normals,
                               View.of(depth, K, cam_T_obj, cfg.carve_spread_px))
            if not np.allclose(A, np.eye(4)):
                # This frame's cloud is the new keyframe's raw cloud; the graph moved it by A.
                self._pose = self._pose @ invert(A)
                cam_T_obj = cam_T_obj @ invert(A)
                obj_T_cam = invert(cam_T_obj)
                self._prev_points = transform(A, self._prev_points)
                self._prev_normals = self._prev_normals @ A[:3, :3].T
        self._models = {}  # the previous frame, and perhaps the keyframes, changed
        self._gray = np.asarray(frame.gray, np.uint8).copy()
        # What the object's pixels read in this fitted frame: the stillness test's reference.
        self._still_ref = (pix, depth.reshape(-1)[pix].copy(), confidence, len(pts_cam),
                           np.asarray(frame.world_T_camera, np.float64).copy())
        self._patch = self._object_patch(self._gray, K, cam_T_obj)
        self._corners = self._detect(self._gray, depth, K, pix if fit_pix is None else fit_pix,
                                     obj_T_cam)

    def _object_patch(self, gray, K, cam_T_obj):
        """(square gray patch centred on the object's centroid, mask of its own pixels) of the
        previous frame's points, for re-detection; None at the image border."""
        pts = transform(cam_T_obj, self._prev_points)
        uv = np.rint(project(pts, K)).astype(int)
        cu, cv = np.rint(project(pts.mean(0)[None], K)[0]).astype(int)
        # Room for the object's pixels turned by any angle about the centre.
        half = int(np.abs(uv - (cu, cv)).max()) * 3 // 2 + 2
        if cu - half < 0 or cv - half < 0 or cu + half >= K.width or cv + half >= K.height:
            return None
        mask = np.zeros((2 * half + 1, 2 * half + 1), np.uint8)
        mask[uv[:, 1] - cv + half, uv[:, 0] - cu + half] = 255
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))  # thinned
        return gray[cv - half:cv + half + 1, cu - half:cu + half + 1].copy(), mask

    def _detect(self, gray, depth, K, pix, obj_T_cam):
        """Corners on the object's pixels, with their object-frame 3D points."""
        cfg = self.cfg
        if pix.size == 0:
            return None
        u, v = pix % K.width, pix // K.width
        u0, v0, u1, v1 = u.min(), v.min(), u.max(), v.max()
        mask = np.zeros((v1 - v0 + 1, u1 - u0 + 1), np.uint8)
        mask[v - v0, u - u0] = 255
        # Thinned pixels: close the holes, then keep corners off the silhouette, where depth
        # jumps and the background's texture would drag the flow.
        mask = cv2.dilate(mask, np.ones((5, 5), np.uint8))
        mask = cv2.erode(mask, np.ones((7, 7), np.uint8))
        crop = gray[v0:v1 + 1, u0:u1 + 1]
        c = cv2.goodFeaturesToTrack(crop, cfg.max_corners, cfg.corner_quality,
                                    cfg.corner_min_distance_px, mask=mask, blockSize=5)
        if c is None:
            return None
        uv = c.reshape(-1, 2).astype(np.float64) + (u0, v0)
        ui, vi = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
        z = depth[vi, ui].astype(np.float64)
        ok = z > 0
        if ok.sum() < cfg.min_feature_inliers:
            return None
        uv, z = uv[ok], z[ok]
        X = np.stack([(uv[:, 0] - K.cx) / K.fx * z, (uv[:, 1] - K.cy) / K.fy * z, z], 1)
        return uv.astype(np.float32), transform(obj_T_cam, X)


class ThreadedTracker:
    """Runs a Tracker in its own thread at the camera's rate while control runs elsewhere.

    `submit(frame)` hands over the newest frame (an older one not yet taken is dropped: the
    tracker always works on the freshest image); `latest()` returns the newest TrackResult.
    """

    def __init__(self, tracker: Tracker):
        self.tracker = tracker
        self._cond = threading.Condition()
        self._pending: tuple | None = None
        self._latest: TrackResult | None = None
        self._error: BaseException | None = None
        self._stop = False
        self._thread: threading.Thread | None = None
        self.processed = 0
        self.dropped = 0

    def start(self, frame: Frame, mask, world_T_object, **kwargs) -> TrackResult:
        res = self.tracker.start(frame, mask, world_T_object, **kwargs)
        with self._cond:
            self._latest = res
            self._stop = False
        if self._thread is None or not self._thread.is_alive():
            self._thread = threading.Thread(target=self._run, name="yodo-tracker", daemon=True)
            self._thread.start()
        return res

    def submit(self, frame: Frame, mask=None) -> None:
        with self._cond:
            if self._error is not None:
                raise TrackerError("the tracking thread failed") from self._error
            if self._pending is not None:
                self.dropped += 1
            self._pending = (frame, mask)
            self._cond.notify_all()

    def latest(self) -> TrackResult | None:
        with self._cond:
            return self._latest

    def wait(self, timeout_s: float = 5.0) -> TrackResult | None:
        """Block until every submitted frame is processed (for tests and lock-step sims)."""
        with self._cond:
            self._cond.wait_for(lambda: self._pending is None and not self._busy
                                or self._error is not None, timeout_s)
            if self._error is not None:
                raise TrackerError("the tracking thread failed") from self._error
            return self._latest

    _busy = False

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._pending is not None or self._stop)
                if self._stop:
                    return
                frame, mask = self._pending
                self._pending = None
                self._busy = True
            try:
                res = self.tracker.step(frame, mask)
            except BaseException as e:  # surfaced to the caller on the next submit/wait
                with self._cond:
                    self._error, self._busy = e, False
                    self._cond.notify_all()
                return
            with self._cond:
                self._latest, self._busy = res, False
                self.processed += 1
                self._cond.notify_all()

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
