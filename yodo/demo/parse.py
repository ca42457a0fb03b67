"""`yodo parse-demo`: one demonstration video -> the trajectory that CatBC replays (paper Sec. IV).

Sees the video, its calibration, the CAD models of the demo object (a training object) and of
the receptacle, and the NUNOCS model; never the demo's ground truth (the import boundary keeps
``yodo.sim`` out, and a test runs it with the ground-truth file deleted).

1. The first frame (the object alone on the table): background subtraction against the video's
   background frame, the table plane, DBSCAN; the object's cluster is the one on the table whose
   size fits the demo object's model (a hand or an arm in view is larger, or higher).
2. NUNOCS gives the 9D pose; model-based ICP with the demo object's CAD model refines it to the
   instance's 6D pose (from the guess, its box turned onto itself, and turns spread over all
   orientations: ``refine``).
3. The receptacle's pose from the same frame (``perception.receptacle_pose``). A tray's half
   turn is not in its depth: the demo decides it, as the demonstrated cell ends with its negative
   end at the spring, which the tray's model has at -x.
4. The model-free tracker from frame 0 to the end, through the hand's occlusion (a robot
   demonstrator: its own pixels masked and its hand as the prior, ``CellTracker``). A lost frame
   is an error naming it. Each tracked pose is then refined on the demo object's CAD model from
   the points the tracker took for the object (``refine_track``): a model-free track keeps the
   errors of views it never saw.
5. Every pose in the receptacle frame; keypose, sub-goals (``trajectory.py``), attention anchors
   (``attention.py``) in the demo object's NUNOCS coordinates.

Writes ``parsed.npz`` (sub-goals as the category frame's pose in the receptacle frame, the
keypose, anchors, the demo object's NUNOCS shape, the whole tracked trajectory), ``parsed.json``
(a summary with timings) and ``parse.png``, each atomically.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import open3d as o3d
import trimesh
from omegaconf import MISSING

from yodo.demo.attention import anchors
from yodo.demo.trajectory import (ReceptacleDistance, discretise, keypose_index,
                                  rotation_distance_deg)
from yodo.demo.video import DemoVideo
from yodo.errors import ArtifactError, YodoError, require
from yodo.io import atomic_write_bytes, atomic_write_json, read_json, write_npz
from yodo.perception.cell_tracking import CellTracker, CellTrackingConfig, holds_object
from yodo.perception.cloud import (HALF_TURN, PerceptionError, backproject, invert, o3d_cloud,
                                  transform)
from yodo.perception.segmentation import SegmentationConfig, object_on_table
from yodo.perception.tracker import TrackerConfig
from yodo.policy.observe import robot_free

log = logging.getLogger("yodo.parse_demo")
reg = o3d.pipelines.registration


@dataclass
class RefineConfig:
    model_samples: int = 4000
    icp_distances_m: tuple[float, ...] = (0.01, 0.004, 0.0015)
    icp_iterations: int = 40
    random_starts: int = 96  # besides the guess's 24 box turns
    keep: int = 6  # starts refined past the coarsest stage
    # Each tracked frame, refined on the model (refine_track): off with track=false.
    track: bool = True
    track_icp_distances_m: tuple[float, ...] = (0.003, 0.001)
    track_min_fitness: float = 0.6
    track_max_correction_m: float = 0.005
    track_max_correction_deg: float = 5.0
    # The object found afresh in the last frame, the demonstrator's hand gone from it; where the
    # track ends elsewhere, the model follows the object back from there (``back_from_the_end``).
    end: bool = True
    end_agree_m: float = 0.001
    end_agree_deg: float = 1.0
    end_near_m: float = 0.006  # the points taken for the object: this near the model at its last pose


@dataclass
class ParseDemoConfig:
    demo_dir: str = MISSING  # results/demos/<task>/<strategy>: reads video.npz, writes parsed.*
    # Where parsed.* go instead (a study's own parse of the same video, e.g. another keypose).
    out_dir: Optional[str] = None
    nunocs_dir: str = "results/nunocs"  # <nunocs_dir>/<category>/model.pt
    assets_dir: str = "results/assets"
    keypose_distance_m: float = 0.05
    discretisation_mm: float = 2.0
    discretisation_deg: float = 2.0
    model_points: int = 2000  # the demo object's NUNOCS shape: points sampled on its CAD model
    anchor: str = "centroid"  # centroid (of the contact) | argmax (the paper's) | origin (none): attention.py
    anchor_contact_m: float = 5e-4  # the centroid's weights fall by e every this much farther
    seed: int = 0
    # The tracker's tolerance (1 mm + 0.1 %), not the datagen default's 3 mm + 0.5 %, which
    # takes most of a thin gear lying flat at the cell camera's range.
    segmentation: SegmentationConfig = field(default_factory=lambda: SegmentationConfig(
        background_tol_m=0.001, background_tol_rel=0.001))
    refine: RefineConfig = field(default_factory=RefineConfig)
    # Four keyframes in the tracker's local model, not the cell's eight: a person's palm hides
    # the cell as it turns it upright, and with eight the standing demo's sub-goals came out
    # 2.8 mm / 5.6 degrees off (four: 0.02 mm / 0.06; docs/demonstrations.md).
    tracking: CellTrackingConfig = field(default_factory=lambda: CellTrackingConfig(
        tracker=TrackerConfig(model_keyframes=4)))


def validate(cfg: ParseDemoConfig) -> None:
    from yodo.perception.cell_tracking import validate as validate_tracking
    from yodo.perception.segmentation import validate as validate_segmentation

    require(0 < cfg.keypose_distance_m < 1, "keypose_distance_m",
            f"must be in (0, 1) metres, got {cfg.keypose_distance_m}")
    require(cfg.discretisation_mm > 0, "discretisation_mm", "must be > 0")
    require(cfg.discretisation_deg > 0, "discretisation_deg", "must be > 0")
    require(cfg.model_points >= 100, "model_points", "must be >= 100")
    from yodo.demo.attention import MODES

    require(cfg.anchor in MODES, "anchor", f"must be one of {', '.join(MODES)}, got {cfg.anchor!r}")
    require(cfg.anchor_contact_m > 0, "anchor_contact_m", "must be > 0")
    require(cfg.refine.model_samples >= 100, "refine.model_samples", "must be >= 100")
    require(cfg.refine.random_starts >= 0, "refine.random_starts", "must be >= 0")
    require(cfg.refine.keep >= 1, "refine.keep", "must be >= 1")
    require(0 <= cfg.refine.track_min_fitness <= 1, "refine.track_min_fitness", "must be in [0, 1]")
    require(len(cfg.refine.icp_distances_m) > 0 and all(d > 0 for d in cfg.refine.icp_distances_m),
            "refine.icp_distances_m", "needs at least one positive distance")
    validate_segmentation(cfg.segmentation)
    validate_tracking(cfg.tracking)


@dataclass
class SceneModels:
    """The CAD models the parse may use: the demo object's (training) and the receptacle's."""

    entry: dict
    mesh: trimesh.Trimesh
    receptacle: dict
    receptacle_mesh: trimesh.Trimesh

    @property
    def bounds(self) -> np.ndarray:
        return np.asarray(self.entry["bounds_m"], np.float64)

    def nunocs(self, pts_obj: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds
        return (pts_obj - lo) / (hi - lo)

    @property
    def obj_T_box(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = self.bounds.mean(0)
        return T

    @property
    def symmetric_axis(self) -> bool:
        return self.entry.get("symmetry", {}).get("type") == "rotation_z"


def load_models(assets_dir: str | Path, meta: dict) -> SceneModels:
    root = Path(assets_dir) / meta["category"]
    manifest = read_json(root / "manifest.json", produced_by="assets")
    entries = {e["name"]: e for e in manifest["instances"]}
    recs = {r["name"]: r for r in manifest["receptacles"]}
    entry = entries.get(meta["object"])
    if entry is None or meta["receptacle"] not in recs:
        raise ArtifactError(f"the demo's object {meta['object']!r} or receptacle "
                            f"{meta['receptacle']!r} is not in {root / 'manifest.json'}")
    if entry["split"] != "train":
        raise YodoError(f"the demo object {meta['object']!r} is a {entry['split']} instance: its "
                        f"CAD model is not the method's to use (demos use training objects)")
    rec = recs[meta["receptacle"]]
    return SceneModels(entry, trimesh.load(root / entry["mesh"], force="mesh"), rec,
                       trimesh.load(root / rec["mesh"], force="mesh"))


def first_segment(video: DemoVideo, models: SceneModels, cfg: ParseDemoConfig, masker=None,
                  index: int = 0):
    """The demo object's cluster in frame ``index`` (0: the first): what fits the demo object's
    model on the table."""
    frame = (robot_free(video.observation(index), masker) if masker is not None
             else video.frame(index))
    size = np.ptp(models.bounds, axis=0)
    seg = object_on_table(frame, background_depth=video.background, cfg=cfg.segmentation,
                          max_size_m=float(np.linalg.norm(size)) + 0.01,
                          max_height_m=float(size.max()) + 0.005)
    return frame, seg


def _starts(world_T_guess: np.ndarray, obj_T_box: np.ndarray, n_random: int,
            seed: int) -> list[np.ndarray]:
    """The guess, the guess with its box's axes turned onto one another (the 24 rotations of a
    cube, about the box centre), then seeded rotations spread over all of SO(3)."""
    from scipy.spatial.transform import Rotation

    cube = sorted(Rotation.create_group("O").as_matrix(), key=lambda R: -np.trace(R))
    spread = Rotation.random(n_random, random_state=seed).as_matrix() if n_random else []
    out = []
    for R in [*cube, *spread]:
        turn = np.eye(4)
        turn[:3, :3] = R
        out.append(world_T_guess @ obj_T_box @ turn @ invert(obj_T_box))
    return out


class ModelFit:
    """Point-to-plane ICP (Tukey-robust, coarse to fine) of observed points onto the demo
    object's CAD model, which the parse may use: it is a training object."""

    def __init__(self, models: SceneModels, cfg: RefineConfig, seed: int):
        pts, idx = trimesh.sample.sample_surface(models.mesh, cfg.model_samples, seed=seed)
        self.model = o3d_cloud(np.asarray(pts))
        self.model.normals = o3d.utility.Vector3dVector(models.mesh.face_normals[idx])
        self.iterations = cfg.icp_iterations

    def __call__(self, src, obj_T_world: np.ndarray, distances) -> tuple[np.ndarray, object]:
        """(obj_T_world fitted, Open3D's last result); src an Open3D cloud (world frame)."""
        T, res = obj_T_world, None
        for d in distances:
            res = reg.registration_icp(
                src, self.model, d, T,
                reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=max(d / 2, 5e-4))),
                reg.ICPConvergenceCriteria(max_iteration=self.iterations))
            T = np.asarray(res.transformation)
        return T, res


def refine(points_world: np.ndarray, world_T_guess: np.ndarray, models: SceneModels,
           fit: ModelFit, cfg: RefineConfig, seed: int) -> tuple[np.ndarray, float, int]:
    """The demo object's 6D pose: ICP onto its CAD model started from NUNOCS's guess and from
    turns of it (``_starts``): which end of a cell is up is a guess of NUNOCS's, and a weak net
    can mix the axes or tilt a thin gear. Every start gets the coarsest stage; the ``keep``
    best go through the finer ones. The best fit (inlier fraction to 1 %, then RMS) wins, the
    guess itself on a tie.
    Returns (world_T_object, inlier RMS, index of the winning start, 0 = NUNOCS's)."""
    src = o3d_cloud(points_world)

    def score(res):
        return (round(res.fitness, 2), -round(res.inlier_rmse, 5))

    coarse = []
    for k, start in enumerate(_starts(world_T_guess, models.obj_T_box, cfg.random_starts, seed)):
        T, res = fit(src, invert(start), cfg.icp_distances_m[:1])
        coarse.append((score(res), -k, T))
    coarse.sort(key=lambda c: (c[0], c[1]), reverse=True)
    best = None
    for _, negk, T in coarse[:cfg.keep]:
        T, res = fit(src, T, cfg.icp_distances_m[1:] or cfg.icp_distances_m[:1])
        key = (score(res), negk)
        if best is None or key > best[0]:
            best = (key, invert(T), res.inlier_rmse, -negk)
    return best[1], float(best[2]), best[3]


def refine_track(video: DemoVideo, poses: np.ndarray, pixels: list, fit: ModelFit,
                 cfg: RefineConfig, *, symmetric_axis: bool) -> tuple[np.ndarray, np.ndarray]:
    """Each tracked pose refined on the demo object's CAD model, from the points the tracker
    took for the object in that frame: the model-free track keeps its errors (a view it never
    saw, a hand over it), a model does not. The fit is taken when it explains at least
    ``track_min_fitness`` of the points and moves the pose by no more than
    ``track_max_correction_*`` (a spin about a symmetry axis is none).
    Returns (poses, whether each frame was refined)."""
    out, taken = poses.copy(), np.zeros(len(poses), bool)
    cam = np.asarray(video.world_T_camera, np.float64)
    for i, pix in enumerate(pixels):
        if pix is None or len(pix) < 20:
            continue
        pts, _ = backproject(video.depth[i], video.intrinsics, np.asarray(pix))
        if len(pts) < 20:
            continue
        T, res = fit(o3d_cloud(transform(cam, pts)), invert(poses[i]), cfg.track_icp_distances_m)
        world_T = invert(T)
        if _fit_taken(res, world_T, poses[i], cfg, symmetric_axis):
            out[i], taken[i] = world_T, True
    return out, taken


def _fit_taken(res, world_T: np.ndarray, prior: np.ndarray, cfg: RefineConfig,
               symmetric_axis: bool) -> bool:
    """Whether a model fit from prior is taken: it explains at least ``track_min_fitness`` of
    the points and moves the pose by no more than ``track_max_correction_*``."""
    moved = np.linalg.norm(world_T[:3, 3] - prior[:3, 3])
    # A spin about the axis of a solid of revolution is free to ICP and no correction.
    turned = rotation_distance_deg(world_T[:3, :3], prior[:3, :3], symmetric_axis)
    return (res.fitness >= cfg.track_min_fitness and moved <= cfg.track_max_correction_m
            and turned <= cfg.track_max_correction_deg)


def _locate(video: DemoVideo, index: int, models: SceneModels, cfg: ParseDemoConfig, nunocs,
            fit: ModelFit, masker=None):
    """(frame, segment, NUNOCS's pose, world_T_object refined on the model) in one frame."""
    from yodo.nunocs.infer import predict

    frame, seg = first_segment(video, models, cfg, masker, index)
    pose9 = predict(nunocs, seg.points_camera)
    guess = np.asarray(frame.world_T_camera) @ pose9.camera_T_nunocs @ invert(models.obj_T_box)
    world_T_obj, rmse, start = refine(seg.points_world, guess, models, fit, cfg.refine, cfg.seed)
    return frame, seg, pose9, world_T_obj, rmse, start


def _near_model(video: DemoVideo, index: int, world_T_obj: np.ndarray, fit: ModelFit,
                near_m: float, seg: SegmentationConfig) -> np.ndarray:
    """The frame's points in front of the background (by the segmentation's tolerance) within
    near_m of the model posed at world_T_obj (world frame)."""
    from scipy.spatial import cKDTree

    depth, bg = video.depth[index], video.background
    tol = seg.background_tol_m + seg.background_tol_rel * bg
    front = (depth > 0) & ((bg <= 0) | (depth < bg - tol))
    pts, _ = backproject(depth, video.intrinsics, np.flatnonzero(front.reshape(-1)))
    world = transform(np.asarray(video.world_T_camera, np.float64), pts)
    model = transform(world_T_obj, np.asarray(fit.model.points))
    d, _ = cKDTree(model).query(world, distance_upper_bound=near_m)
    return world[np.isfinite(d)]


def back_from_the_end(video: DemoVideo, poses: np.ndarray, taken: np.ndarray,
                      world_T_end: np.ndarray, fit: ModelFit, cfg: RefineConfig,
                      segmentation: SegmentationConfig, *,
                      symmetric_axis: bool) -> tuple[np.ndarray, dict]:
    """The track mended from its end: where the object found afresh in the last frame
    (world_T_end) is not where the track ended (a hand that pressed a cell level in a tray led
    the tracker off it, and the model fit could not follow: too little of the cell showed), the
    model follows the object back from there, frame by frame from the later frame's pose (on
    the points near it), while its fit is taken (``track_*`` bounds) and until it meets a frame
    whose model fit agreed. Frames between the last such frame and the first reached from the
    end are bridged (the object moved on between them). Returns (poses, what was done)."""
    from scipy.spatial.transform import Rotation, Slerp

    def agree(a, b):
        return (np.linalg.norm(a[:3, 3] - b[:3, 3]) <= cfg.end_agree_m
                and rotation_distance_deg(a[:3, :3], b[:3, :3], symmetric_axis) <= cfg.end_agree_deg)

    n = len(poses)
    info = dict(end_agreed=bool(agree(world_T_end, poses[-1])), from_end=0, bridged=0)
    if info["end_agreed"]:
        return poses, info
    back = {n - 1: world_T_end}
    met = None
    for i in range(n - 2, -1, -1):
        prior = back[i + 1]
        pts = _near_model(video, i, prior, fit, cfg.end_near_m, segmentation)
        if len(pts) < 20:
            break
        T, res = fit(o3d_cloud(pts), invert(prior), cfg.track_icp_distances_m)
        world_T = invert(T)
        if not _fit_taken(res, world_T, prior, cfg, symmetric_axis):
            break
        if taken[i] and agree(world_T, poses[i]):
            met = i
            break
        back[i] = world_T
    first = min(back)
    out = poses.copy()
    for i, T in back.items():
        out[i] = T
    # The last frame before those whose model fit was taken: the bridge's other end.
    before = met if met is not None else next((i for i in range(first - 1, -1, -1) if taken[i]), None)
    if before is not None and first - before > 1:
        a, b = out[before], out[first]
        u = (np.arange(before + 1, first) - before) / (first - before)
        R = Slerp([0.0, 1.0], Rotation.from_matrix([a[:3, :3], b[:3, :3]]))(u).as_matrix()
        for k, i in enumerate(range(before + 1, first)):
            out[i, :3, :3] = R[k]
            out[i, :3, 3] = (1 - u[k]) * a[:3, 3] + u[k] * b[:3, 3]
        info["bridged"] = int(first - before - 1)
    info["from_end"] = len(back)
    return out, info


def _track(video: DemoVideo, frame0, mask, world_T_obj, models: SceneModels,
           cfg: ParseDemoConfig):
    """Per-frame world_T_object and confidence; raises naming the first lost frame."""
    tracker = CellTracker(cfg.tracking, background_depth=video.background)
    if video.robot:
        tracker.start(video.observation(0), mask, world_T_obj, bounds=models.bounds)
    else:  # a person's hand: no kinematics to mask it or to predict from
        tracker.tracker.start(frame0, mask, world_T_obj, bounds=models.bounds)
    poses, conf, pixels = [world_T_obj], [1.0], [np.flatnonzero(mask.reshape(-1))]
    t0 = time.perf_counter()
    for i in range(1, len(video)):
        if video.robot:
            held = holds_object(float(video.opening_cmd_m[i]), float(video.opening_m[i]),
                                min_gap_m=cfg.tracking.hold_min_gap_m)
            res = tracker.step(video.observation(i), holding=held)
        else:
            res = tracker.tracker.step(video.frame(i))
        if res.lost:
            raise YodoError(f"the tracker lost the demo object at frame {i} of {len(video)} "
                            f"(t = {video.t[i]:.1f} s): {res.reason}; no parse written")
        poses.append(res.pose)
        conf.append(res.confidence)
        pixels.append(res.mask)
        if i % 50 == 0:
            log.info("tracked %d / %d frames", i, len(video))
    ms = (time.perf_counter() - t0) * 1e3 / max(1, len(video) - 1)
    return np.stack(poses), np.asarray(conf), pixels, ms


def parse(cfg: ParseDemoConfig) -> dict:
    from yodo.nunocs.infer import load_model
    from yodo.perception.receptacle_pose import estimate_receptacle_pose

    validate(cfg)
    timings = {}
    t_all = time.perf_counter()
    video = DemoVideo.load(Path(cfg.demo_dir) / "video.npz")
    out = Path(cfg.out_dir or cfg.demo_dir)
    meta = video.meta
    models = load_models(cfg.assets_dir, meta)
    model_path = Path(cfg.nunocs_dir) / meta["category"] / "model.pt"
    nunocs = load_model(model_path)
    if nunocs.category and nunocs.category != meta["category"]:
        raise YodoError(f"NUNOCS model {model_path} is for {nunocs.category!r}, the demo "
                        f"object is a {meta['category']!r}")
    masker = None
    if video.robot:
        from yodo.perception.robot_mask import RobotMasker

        masker = RobotMasker(None, front_tol_m=cfg.tracking.robot_front_tol_m,
                             margin_m=cfg.tracking.robot_margin_m)

    t = time.perf_counter()
    fit = ModelFit(models, cfg.refine, cfg.seed)
    frame0, seg, pose9, world_T_obj, rmse, start = _locate(video, 0, models, cfg, nunocs, fit, masker)
    timings["start_ms"] = (time.perf_counter() - t) * 1e3

    t = time.perf_counter()
    rec_est = estimate_receptacle_pose(frame0, models.receptacle_mesh, meta["receptacle_kind"],
                                       segmentation=cfg.segmentation)
    world_T_rec = rec_est.world_T_receptacle
    timings["receptacle_ms"] = (time.perf_counter() - t) * 1e3

    world_T_objs, confidence, pixels, timings["track_ms_per_frame"] = _track(
        video, frame0, seg.mask, world_T_obj, models, cfg)
    refined = np.zeros(len(video), bool)
    if cfg.refine.track:
        t = time.perf_counter()
        world_T_objs, refined = refine_track(video, world_T_objs, pixels, fit, cfg.refine,
                                             symmetric_axis=models.symmetric_axis)
        timings["refine_ms_per_frame"] = (time.perf_counter() - t) * 1e3 / len(video)
    mended = None
    if cfg.refine.track and cfg.refine.end:
        t = time.perf_counter()
        try:
            *_, world_T_end, _, _ = _locate(video, len(video) - 1, models, cfg, nunocs, fit, masker)
        except PerceptionError as e:  # the hand still over it: the track stands as it is
            log.info("the last frame shows no object on its own (%s): the track is not mended", e)
        else:
            # Where it is, from the last frame; which end is which, from the track (no demo turns
            # a cell over end for end, and its ends look alike from above a tray's walls).
            turned = world_T_end @ models.obj_T_box @ HALF_TURN @ invert(models.obj_T_box)
            if turned[:3, 2] @ world_T_objs[-1][:3, 2] > world_T_end[:3, 2] @ world_T_objs[-1][:3, 2]:
                world_T_end = turned
            world_T_objs, mended = back_from_the_end(
                video, world_T_objs, refined, world_T_end, fit, cfg.refine, cfg.segmentation,
                symmetric_axis=models.symmetric_axis)
        timings["end_ms"] = (time.perf_counter() - t) * 1e3
    if meta["receptacle_kind"] == "battery_tray":
        world_T_rec = _tray_half_turn(world_T_rec, world_T_objs[-1], models)

    t = time.perf_counter()
    rec_T_obj = np.einsum("ij,njk->nik", invert(world_T_rec), world_T_objs)
    pts, _ = trimesh.sample.sample_surface(models.mesh, cfg.model_points, seed=cfg.seed)
    pts = np.asarray(pts)
    distance = ReceptacleDistance.of(models.receptacle, models.receptacle_mesh)
    key = keypose_index(rec_T_obj, pts, distance, cfg.keypose_distance_m)
    centre = models.bounds.mean(0)
    sub = discretise(rec_T_obj, key, step_mm=cfg.discretisation_mm,
                     step_deg=cfg.discretisation_deg, symmetric_axis=models.symmetric_axis,
                     origin=centre)
    anchor_pts, anchor_omega = anchors(rec_T_obj[sub], pts, distance, mode=cfg.anchor,
                                       contact_m=cfg.anchor_contact_m, origin=centre)
    timings["trajectory_ms"] = (time.perf_counter() - t) * 1e3
    timings["total_s"] = time.perf_counter() - t_all

    arrays = dict(
        subgoal_frames=np.asarray(sub), keypose_frame=np.array(key),
        # The category frame (the NUNOCS box) of the demo object, in the receptacle frame.
        subgoals=rec_T_obj[sub] @ models.obj_T_box,
        subgoals_object=rec_T_obj[sub],
        anchors_nunocs=models.nunocs(anchor_pts), anchor_omega_m=anchor_omega,
        anchor_mode=np.array(cfg.anchor), anchor_contact_m=np.array(cfg.anchor_contact_m),
        shape_points=pts, shape_nunocs=models.nunocs(pts), extents=np.ptp(models.bounds, axis=0),
        obj_T_box=models.obj_T_box, trajectory=rec_T_obj, world_T_object=world_T_objs,
        world_T_receptacle=world_T_rec, confidence=confidence, t=video.t,
        meta=np.array(repr(meta)))
    summary = dict(task=meta["task"], strategy=meta["strategy"], object=meta["object"],
                   frames=len(video), keypose_frame=int(key), n_subgoals=len(sub),
                   start_icp_rmse_mm=rmse * 1e3, start_turned=start != 0, receptacle_fitness=rec_est.fitness,
                   nunocs_upside_down_p=pose9.upside_down_p,
                   poor_frames=int((confidence < 0.5).sum()),
                   model_refined_frames=int(refined.sum()), mended_from_end=mended, timings=timings,
                   frames_per_s=1e3 / (timings["track_ms_per_frame"]
                                       + timings.get("refine_ms_per_frame", 0.0)))
    from yodo.demo.figure import parse_figure

    png = parse_figure(video, arrays, models)
    write_npz(out / "parsed.npz", **arrays)
    atomic_write_json(out / "parsed.json", summary)
    atomic_write_bytes(out / "parse.png", png)
    return summary


def _tray_half_turn(world_T_rec: np.ndarray, world_T_obj_end: np.ndarray,
                    models: SceneModels) -> np.ndarray:
    """Of the tray's two poses a half turn apart, the one that has the demonstrated cell's
    negative end (its frame's origin; +z runs to the nub) at the spring's end (-x)."""
    rec_T_obj = invert(world_T_rec) @ world_T_obj_end
    nub = rec_T_obj[:3, :3] @ [0.0, 0.0, models.bounds[1, 2]] + rec_T_obj[:3, 3]
    if rec_T_obj[0, 3] > nub[0]:
        return world_T_rec @ np.diag([-1.0, -1.0, 1.0, 1.0])
    return world_T_rec


def run_stage(cfg: ParseDemoConfig) -> None:
    s = parse(cfg)  # `yodo parse-demo` runs on one core (Stage.one_core): the same parse every run
    print(f"parse-demo: {s['task']} {s['strategy']}: {s['frames']} frames tracked at "
          f"{s['frames_per_s']:.0f} frames/s, keypose at frame {s['keypose_frame']}, "
          f"{s['n_subgoals']} sub-goals -> {cfg.out_dir or cfg.demo_dir}")
