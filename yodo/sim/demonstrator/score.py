"""`yodo score-demo`: how well a parse recovered its demonstration, against the demo's ground
truth (scoring only: the parse itself never reads it).

Per sub-goal, the parsed pose (receptacle frame, from the estimated receptacle pose and the
tracked object) against the true one at the same frame: the position of the object's box centre
(which no symmetry moves) in mm, and the rotation in degrees modulo the object's symmetry (the
angle between the axes for a solid of revolution; unsigned where it may be turned over). Also:
the keypose's true distance from the receptacle, the parsed anchors' distance from the anchors
that the true poses give (and how much farther from the receptacle the parsed anchor truly
is than the true one), and the frames the tracker lost.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import MISSING

from yodo.demo.attention import anchors
from yodo.demo.parse import load_models
from yodo.demo.trajectory import ReceptacleDistance, rotation_distance_deg
from yodo.io import atomic_write_json, read_npz


@dataclass
class ScoreDemoConfig:
    demo_dir: str = MISSING  # results/demos/<task>/<strategy>: video, ground_truth, parsed
    assets_dir: str = "results/assets"
    out: str = MISSING  # .../parse_metrics.json


def validate(cfg: ScoreDemoConfig) -> None:
    from yodo.errors import require

    require(bool(cfg.demo_dir), "demo_dir", "must name a demo's directory")


def pose_errors(T_est: np.ndarray, T_true: np.ndarray, centre: np.ndarray, *, axis: bool,
                flip: bool) -> tuple[np.ndarray, np.ndarray]:
    """(position mm, rotation deg) per pose pair, modulo the symmetry."""
    p_est = np.einsum("nij,j->ni", T_est[:, :3, :3], centre) + T_est[:, :3, 3]
    p_true = np.einsum("nij,j->ni", T_true[:, :3, :3], centre) + T_true[:, :3, 3]
    pos = np.linalg.norm(p_est - p_true, axis=1) * 1e3
    rot = np.array([rotation_distance_deg(a[:3, :3], b[:3, :3], axis, flip)
                    for a, b in zip(T_est, T_true)])
    return pos, rot


def gauge(rec_T_obj: np.ndarray, world_T_rec_est: np.ndarray, world_T_rec_true: np.ndarray,
          kind: str) -> np.ndarray:
    """The parsed trajectory in the true receptacle's frame as far as the receptacle defines
    one: a shaft's or a platform's yaw is anyone's (a solid of revolution), so the estimate's
    is turned onto the truth's about the receptacle's axis; a tray's is its own."""
    if kind == "battery_tray":
        return rec_T_obj
    rel = np.linalg.inv(world_T_rec_true) @ world_T_rec_est
    yaw = np.arctan2(rel[1, 0], rel[0, 0])
    Rz = np.eye(4)
    Rz[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    return np.einsum("ij,njk->nik", Rz, rec_T_obj)


def score(cfg: ScoreDemoConfig) -> dict:
    import ast

    d = Path(cfg.demo_dir)
    parsed = read_npz(d / "parsed.npz", what="parsed demo", produced_by="parse_demo")
    truth = read_npz(d / "ground_truth.npz", what="demo ground truth", produced_by="record_demo")
    meta = ast.literal_eval(str(parsed["meta"]))
    models = load_models(cfg.assets_dir, meta)
    parse_cfg = dict(anchor=str(parsed["anchor_mode"]),
                     anchor_contact_m=float(parsed["anchor_contact_m"]))
    sym = models.entry.get("symmetry", {})
    axis, flip = models.symmetric_axis, bool(sym.get("flip", False))
    true_rec = truth["receptacle_pose"]
    true_traj = np.einsum("ij,njk->nik", np.linalg.inv(true_rec), truth["object_pose"])
    parsed_traj = gauge(parsed["trajectory"], parsed["world_T_receptacle"], true_rec,
                        meta["receptacle_kind"])
    frames = parsed["subgoal_frames"]
    centre = models.bounds.mean(0)
    pos, rot = pose_errors(parsed_traj[frames], true_traj[frames], centre, axis=axis,
                           flip=flip)
    all_pos, all_rot = pose_errors(parsed_traj, true_traj, centre, axis=axis, flip=flip)
    pts = parsed["shape_points"]
    distance = ReceptacleDistance.of(models.receptacle, models.receptacle_mesh)
    key = int(parsed["keypose_frame"])
    T = true_traj[key]
    key_dist = float(distance(pts @ T[:3, :3].T + T[:3, 3]).min())
    # Anchors as the points of contact they stand for, in the receptacle's frame: an object
    # symmetric about its axis has no angle of its own about it, so its anchor's coordinates
    # are only defined with the pose they go with.
    true_anchor, true_omega = anchors(true_traj[frames], pts, distance, mode=parse_cfg["anchor"],
                                      contact_m=parse_cfg["anchor_contact_m"])
    parsed_anchor = parsed["anchors_nunocs"] * parsed["extents"] + models.bounds[0]
    at_parsed = np.einsum("nij,nj->ni", parsed_traj[frames, :3, :3], parsed_anchor) + \
        parsed_traj[frames, :3, 3]
    at_true = np.einsum("nij,nj->ni", true_traj[frames, :3, :3], true_anchor) + \
        true_traj[frames, :3, 3]
    anchor_mm = np.linalg.norm(at_parsed - at_true, axis=1) * 1e3
    # Where many points are about as near (a bore around its shaft), which one is the argmax
    # is arbitrary: how much farther from the receptacle the parsed anchor is says more.
    gap_mm = None
    if parse_cfg["anchor"] == "argmax":
        gap_mm = (distance(at_parsed) - true_omega) * 1e3
    # A shaft or a platform has only a tilt; a tray's yaw counts (its half turn included).
    rec_pos, rec_rot = pose_errors(parsed["world_T_receptacle"][None],
                                   truth["receptacle_pose"][None], np.zeros(3),
                                   axis=meta["receptacle_kind"] != "battery_tray", flip=False)
    metrics = dict(
        task=meta["task"], strategy=meta["strategy"], object=meta["object"],
        demo_success=bool(truth["success"]), n_subgoals=int(len(frames)),
        pos_err_mm_median=float(np.median(pos)), pos_err_mm_max=float(pos.max()),
        rot_err_deg_median=float(np.median(rot)), rot_err_deg_max=float(rot.max()),
        keypose_distance_m=key_dist, keypose_frame=key,
        anchor_err_mm_median=float(np.median(anchor_mm)), anchor_err_mm_max=float(anchor_mm.max()),
        # An argmax anchor is one of the contact's points (None for a centroid, inside it).
        anchor_omega_gap_mm_median=None if gap_mm is None else float(np.median(gap_mm)),
        anchor_omega_gap_mm_max=None if gap_mm is None else float(gap_mm.max()),
        frames_lost=0,  # a parse that loses a frame fails instead of writing parsed.npz
        frames=int(len(true_traj)),
        trajectory_pos_err_mm_median=float(np.median(all_pos)),
        trajectory_pos_err_mm_max=float(all_pos.max()),
        trajectory_rot_err_deg_max=float(all_rot.max()),
        start_pos_err_mm=float(all_pos[0]), start_rot_err_deg=float(all_rot[0]),
        receptacle_pos_err_mm=float(rec_pos[0]), receptacle_rot_err_deg=float(rec_rot[0]))
    atomic_write_json(cfg.out, metrics)
    return metrics


def run_stage(cfg: ScoreDemoConfig) -> None:
    m = score(cfg)
    print(f"score-demo: {m['task']} {m['strategy']}: {m['n_subgoals']} sub-goals, position "
          f"{m['pos_err_mm_median']:.2f} / {m['pos_err_mm_max']:.2f} mm (median / max), rotation "
          f"{m['rot_err_deg_median']:.2f} / {m['rot_err_deg_max']:.2f} deg, keypose at "
          f"{m['keypose_distance_m'] * 100:.2f} cm -> {cfg.out}")

