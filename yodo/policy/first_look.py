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
    if receptacle_params is not None and demo_receptacle_params is not None:
        kind = demo.meta["receptacle_kind"]
        carry = task_frame(receptacle_kind, receptacle_params) @ np.linalg.inv(
            task_frame(kind, demo_receptacle_params))
        targets_rec = np.einsum("ij,njk->nik", carry, targets_rec)
    frame = robot_free(obs, masker)
    # Without the test object: a cell lying beside a tray has nearly the footprint of a wall.
    others = Frame(frame.gray, np.where(start.segment.mask, 0.0, frame.depth).astype(np.float32),
                   frame.segmentation, frame.intrinsics, frame.world_T_camera, frame.timestamp_s)
    rec = estimate_receptacle_pose(others, receptacle_mesh, receptacle_kind,
                                   near_world=near_receptacle,
                                   segmentation=cfg.segmentation).world_T_receptacle
    if tray is not None:  # a tray is half-turn symmetric but for its spring
        pts, _ = backproject(check_depth(others.depth, others.intrinsics), others.intrinsics)
        rec = spring_end_first(transform(np.asarray(others.world_T_camera, np.float64), pts), rec,
                               tray)
    half = np.asarray(start.extents) / 2
    grasps = grasp_poses(task, start.world_T_box, np.array([-half, half]), spec, tray=tray)
    obstacles = perceive_obstacles(frame, receptacle_mesh=receptacle_mesh, world_T_receptacle=rec,
                                   object_mask=start.segment.mask)
    return FirstLook(start, rec, rigid(np.einsum("ij,njk->nik", rec, targets_rec)), anchors,
                     grasps, obstacles)
