"""The collision world a policy plans in, from perception alone (paper Sec. IV-E's long-range
motion): the table plane, the receptacle's CAD model at its estimated pose, and every other
cluster of scene points as an obstacle (the wall of the obstacle layout), never the simulator's
geometry.

A cluster is seen from one side: its obstacle is the convex hull of its points and of their
drop onto the table (what stands on a table reaches down to it); what the camera does not see
is no obstacle (the 2 cm of the wall nearest the robot's base). The test object's own pixels,
the robot's (from its kinematics) and the receptacle's (within a margin of its model at the
estimate) are not obstacles. The result has the form of ``YodoTaskEnv.planning_obstacles()``:
dicts of name, kind ("box" | "mesh"), world_T and size or mesh, for the same planners.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from yodo.observation import Frame
from yodo.perception.cloud import backproject, check_depth, transform
from yodo.perception.segmentation import SegmentationConfig, cluster, fit_plane


@dataclass
class SceneConfig:
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    receptacle_margin_m: float = 0.004  # points this near the receptacle's model are its own
    min_obstacle_points: int = 60
    # The table is the cell's fixture, known as the camera's calibration is.
    table_size_m: tuple[float, float, float] = (1.4, 1.2, 0.05)
    table_center_xy_m: tuple[float, float] = (0.45, 0.0)


def _drop_to_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    n = plane[:3]
    return points - np.outer(points @ n + plane[3], n)


def perceive_obstacles(frame: Frame, *, receptacle_mesh: trimesh.Trimesh,
                       world_T_receptacle: np.ndarray, object_mask=None,
                       cfg: SceneConfig | None = None) -> list[dict]:
    """The planning world of one frame (robot pixels already out of its depth)."""
    import open3d as o3d

    cfg = cfg or SceneConfig()
    seg = cfg.segmentation
    K = frame.intrinsics
    pts, idx = backproject(check_depth(frame.depth, K), K)
    world = transform(np.asarray(frame.world_T_camera, np.float64), pts)
    plane = fit_plane(world, seg.plane_distance_m, seg.plane_iterations, seg.plane_sample, seg.seed)
    keep = world @ plane[:3] + plane[3] > seg.plane_distance_m
    if object_mask is not None:
        keep &= ~np.asarray(object_mask, bool).reshape(-1)[idx]
    rec = o3d.t.geometry.RaycastingScene()
    local = transform(np.linalg.inv(world_T_receptacle), world[keep])
    rec.add_triangles(o3d.core.Tensor(np.asarray(receptacle_mesh.vertices, np.float32)),
                      o3d.core.Tensor(np.asarray(receptacle_mesh.faces, np.uint32)))
    near = rec.compute_distance(o3d.core.Tensor(local.astype(np.float32))).numpy()
    sel = np.flatnonzero(keep)[near > cfg.receptacle_margin_m]
    table = np.eye(4)
    sx, sy, sz = cfg.table_size_m
    table[:3, 3] = _drop_to_plane(np.array([[*cfg.table_center_xy_m, 0.0]]), plane)[0]
    table[2, 3] -= sz / 2
    out = [dict(name="table", kind="box", world_T=table, size=np.array(cfg.table_size_m)),
           dict(name="receptacle", kind="mesh", world_T=np.asarray(world_T_receptacle),
                mesh=receptacle_mesh.convex_hull)]
    labels = cluster(world[sel], seg) if len(sel) else np.zeros(0, int)
    for k in range(int(labels.max(initial=-1)) + 1):
        p = world[sel][labels == k]
        if len(p) < cfg.min_obstacle_points:
            continue
        hull = trimesh.Trimesh(np.vstack([p, _drop_to_plane(p, plane)])).convex_hull
        out.append(dict(name=f"cluster{k}", kind="mesh", world_T=np.eye(4), mesh=hull))
    return out
