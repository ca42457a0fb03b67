"""What the method knows before it moves (paper Fig. 2, left): from the first frame of a test
scene and a parsed demo, the test object's start estimate, the receptacle's pose, the virtual
target trajectory in the world, the task-relevant grasps and the planning world. Everything here
comes from the Observation, the background frame, the CAD models of the receptacle, the NUNOCS
model and the parsed demo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from yodo.assets.receptacles import task_frame
from yodo.observation import Frame, Observation
from yodo.perception.cloud import backproject, check_depth, rigid, transform
from yodo.perception.receptacle_pose import estimate_receptacle_pose, spring_end_first
from yodo.policy.grasp import grasp_poses
from yodo.policy.observe import ObserveConfig, StartEstimate, estimate_start, robot_free
from yodo.policy.reprojection import DemoTrajectory, virtual_trajectory
from yodo.policy.scene import perceive_obstacles


@dataclass
class FirstLook:
    start: StartEstimate
    world_T_receptacle: np.ndarray
    targets: np.ndarray  # (K, 4, 4) world_T_box of the test object at each sub-goal
    anchors_box: np.ndarray  # (K, 3) the test object's anchor points, its box frame
    grasps: list  # world_T_tcp candidates, in the order to try them
    obstacles: list  # the planning world, as planning_obstacles() gives it


def box_points(start: StartEstimate) -> np.ndarray:
    """The test object's observed points in its estimated box frame."""
    T = start.world_T_box
    return (start.segment.points_world - T[:3, 3]) @ T[:3, :3]


def perceive_receptacle(frame: Frame, object_mask: np.ndarray, receptacle_mesh: trimesh.Trimesh,
                        receptacle_kind: str, *, tray: dict | None = None, near_receptacle=None,
                        cfg: ObserveConfig | None = None) -> np.ndarray:
    """world_T_receptacle from a robot-free frame without the test object's pixels (a cell
    lying beside a tray has nearly the footprint of a wall)."""
    cfg = cfg or ObserveConfig()
    others = Frame(frame.gray, np.where(object_mask, 0.0, frame.depth).astype(np.float32),
                   frame.segmentation, frame.intrinsics, frame.world_T_camera, frame.timestamp_s)
    rec = estimate_receptacle_pose(others, receptacle_mesh, receptacle_kind,
                                   near_world=near_receptacle,
                                   segmentation=cfg.segmentation).world_T_receptacle
    if tray is not None:  # a tray is half-turn symmetric but for its spring
        pts, _ = backproject(check_depth(others.depth, others.intrinsics), others.intrinsics)
        rec = spring_end_first(transform(np.asarray(others.world_T_camera, np.float64), pts), rec,
                               tray)
    return rec


def carry_between_receptacles(targets_rec: np.ndarray, demo: DemoTrajectory, receptacle_kind: str,
                              receptacle_params: dict | None,
                              demo_receptacle_params: dict | None) -> np.ndarray:
    """Demo poses in the demo's receptacle frame carried to the test receptacle's through their
    task frames (a tray of another length); unchanged without both receptacles' parameters."""
    if receptacle_params is None or demo_receptacle_params is None:
        return targets_rec
    carry = task_frame(receptacle_kind, receptacle_params) @ np.linalg.inv(
        task_frame(demo.meta["receptacle_kind"], demo_receptacle_params))
    return np.einsum("ij,njk->nik", carry, targets_rec)


def complete_look(start, frame: Frame, world_T_receptacle: np.ndarray, targets_rec: np.ndarray,
                  anchors_box: np.ndarray, *, task: str, receptacle_mesh: trimesh.Trimesh, spec,
                  tray: dict | None = None) -> FirstLook:
    """The look of a start estimate (anything with ``world_T_box``, ``extents`` and
    ``segment``) and its targets in the receptacle frame: the targets in the world, the
    task-relevant grasps from the estimated box, and the planning world."""
    half = np.asarray(start.extents) / 2
    grasps = grasp_poses(task, start.world_T_box, np.array([-half, half]), spec, tray=tray)
    obstacles = perceive_obstacles(frame, receptacle_mesh=receptacle_mesh,
                                   world_T_receptacle=world_T_receptacle,
                                   object_mask=start.segment.mask)
    targets = rigid(np.einsum("ij,njk->nik", world_T_receptacle, targets_rec))
    return FirstLook(start, world_T_receptacle, targets, anchors_box, grasps, obstacles)


def first_look(obs: Observation, background_depth: np.ndarray, *, task: str, nunocs_model,
               demo: DemoTrajectory, receptacle_mesh: trimesh.Trimesh, receptacle_kind: str,
               masker, spec, tray: dict | None = None, near_receptacle=None,
               transfer: str = "box", cfg: ObserveConfig | None = None,
               receptacle_params: dict | None = None,
               demo_receptacle_params: dict | None = None) -> FirstLook:
    """receptacle_params, demo_receptacle_params: the test's and the demo's receptacle (CAD
    parameters); with both, the targets go from the demo's receptacle to the test one's through
    their task frames."""
    cfg = cfg or ObserveConfig()
    start = estimate_start(obs, background_depth, nunocs_model, masker, cfg)
    targets_rec, anchors = virtual_trajectory(demo, box_points(start), start.pose.nunocs,
                                              transfer=transfer, test_extents=start.extents)
    targets_rec = carry_between_receptacles(targets_rec, demo, receptacle_kind, receptacle_params,
                                            demo_receptacle_params)
    frame = robot_free(obs, masker)
    rec = perceive_receptacle(frame, start.segment.mask, receptacle_mesh, receptacle_kind,
                              tray=tray, near_receptacle=near_receptacle, cfg=cfg)
    return complete_look(start, frame, rec, targets_rec, anchors, task=task,
                         receptacle_mesh=receptacle_mesh, spec=spec, tray=tray)
