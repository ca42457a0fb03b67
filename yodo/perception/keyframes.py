"""The tracker's keyframe pool and the pose graph over it (BundleTrack's memory, simplified).

A frame joins the pool if its view of the object (the rotation camera_R_object) is at least
`min_angle_deg` from every keyframe's; the pool holds at most `capacity` keyframes. When full,
the most redundant keyframe (the one nearest in view to another) leaves, never the first: it
carries the initial pose, the graph's fixed anchor.

Each keyframe keeps the object-frame cloud it was given (its "raw" cloud, placed with the
tracker's pose estimate of that moment) and a correction A_k: the corrected cloud is A_k @ raw.
On insertion the new keyframe is registered by point-to-plane ICP to its nearest keyframes, each
registration an edge A_i^-1 A_j ~ T_ij of an Open3D pose graph (with the ICP's information
matrix); global optimisation over all kept edges then moves every A_k. Drift of a chain of
frame-to-frame estimates is thereby pulled towards all the views that overlap the new one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from yodo.perception.cloud import invert, o3d_cloud, rotation_angle_deg, transform

reg = o3d.pipelines.registration


@dataclass
class Keyframe:
    key: int  # unique id within the pool's life
    frame_index: int
    camera_R_object: np.ndarray  # (3, 3) the view of the object when it was taken
    raw_points: np.ndarray  # (N, 3) object frame, as estimated at insertion
    raw_normals: np.ndarray  # (N, 3)
    correction: np.ndarray  # (4, 4) A_k
    view: object = None  # what the frame saw, kept for the pool's owner (the tracker's View)

    @property
    def points(self) -> np.ndarray:
        return transform(self.correction, self.raw_points)

    @property
    def normals(self) -> np.ndarray:
        return self.raw_normals @ self.correction[:3, :3].T


def view_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return rotation_angle_deg(Ra.T @ Rb)


class KeyframePool:
    def __init__(self, *, min_angle_deg: float = 10.0, capacity: int = 15,
                 edge_neighbours: int = 3, edge_max_angle_deg: float = 60.0,
                 icp_distance_m: float = 0.003, min_edge_fitness: float = 0.3):
        self.min_angle_deg = min_angle_deg
        self.capacity = capacity
        self.edge_neighbours = edge_neighbours
        self.edge_max_angle_deg = edge_max_angle_deg
        self.icp_distance_m = icp_distance_m
        self.min_edge_fitness = min_edge_fitness
        self._edge_estimation = reg.TransformationEstimationPointToPlane(
            reg.TukeyLoss(k=icp_distance_m / 3))
        self.keyframes: list[Keyframe] = []
        self._edges: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # (i, j, T_ij, info)
        self._next_key = 0
        self.optimisations = 0

    def __len__(self) -> int:
        return len(self.keyframes)

    def angles_deg(self, camera_R_object: np.ndarray) -> np.ndarray:
        """view_angle_deg to every keyframe, at once (asked several times a frame)."""
        if not self.keyframes:
            return np.empty(0)
        Rs = np.stack([k.camera_R_object for k in self.keyframes])
        c = (np.einsum("nij,ij->n", Rs, camera_R_object) - 1.0) / 2.0  # trace(Ra^T Rb)
        return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))

    def wants(self, camera_R_object: np.ndarray) -> bool:
        """Whether this view is new: at least min_angle_deg from every keyframe."""
        return not self.keyframes or bool(self.angles_deg(camera_R_object).min()
                                          >= self.min_angle_deg)

    def nearest(self, camera_R_object: np.ndarray, k: int) -> list[Keyframe]:
        if not self.keyframes:
            return []
        order = np.argsort(self.angles_deg(camera_R_object), kind="stable")
        return [self.keyframes[i] for i in order[:k]]

    def add(self, frame_index: int, camera_R_object: np.ndarray, points: np.ndarray,
            normals: np.ndarray, view=None) -> np.ndarray:
        """Insert a keyframe; returns its correction A (identity for the first one)."""
        kf = Keyframe(self._next_key, frame_index, camera_R_object.copy(), points.copy(),
                      normals.copy(), np.eye(4), view)
        self._next_key += 1
        if not self.keyframes:
            self.keyframes.append(kf)
            return kf.correction
        if len(self.keyframes) >= self.capacity:
            self._evict()
        neighbours = [n for n, a in zip(self.nearest(camera_R_object, self.edge_neighbours),
                                        np.sort(self.angles_deg(camera_R_object)))
                      if a <= self.edge_max_angle_deg]
        self.keyframes.append(kf)
        for nb in neighbours:
            self._add_edge(nb, kf)
        if any(e[1] == kf.key for e in self._edges):
            self._optimise()
        return kf.correction

    def _evict(self) -> None:
        if len(self.keyframes) < 3:
            return
        R = [k.camera_R_object for k in self.keyframes]
        nearest = [min(view_angle_deg(R[i], R[j]) for j in range(len(R)) if j != i)
                   for i in range(1, len(R))]
        gone = self.keyframes.pop(1 + int(np.argmin(nearest)))
        self._edges = [e for e in self._edges if gone.key not in (e[0], e[1])]

    def _add_edge(self, target: Keyframe, source: Keyframe) -> None:
        # The new keyframe's raw cloud starts where the tracker put it: init = A_i^-1 A_j.
        init = invert(target.correction) @ source.correction
        src = o3d_cloud(source.raw_points, source.raw_normals)
        dst = o3d_cloud(target.raw_points, target.raw_normals)
        # Robust (Tukey): two views overlap only in part, and the points one sees that the
        # other does not, matched to whatever is near, bias a least-squares fit by degrees.
        res = reg.registration_icp(src, dst, self.icp_distance_m, init, self._edge_estimation,
                                   reg.ICPConvergenceCriteria(max_iteration=20))
        if res.fitness < self.min_edge_fitness:
            return
        info = reg.get_information_matrix_from_point_clouds(src, dst, self.icp_distance_m,
                                                            res.transformation)
        self._edges.append((target.key, source.key, np.asarray(res.transformation), info))

    def _optimise(self) -> None:
        index = {k.key: n for n, k in enumerate(self.keyframes)}
        graph = reg.PoseGraph()
        for k in self.keyframes:
            graph.nodes.append(reg.PoseGraphNode(k.correction))
        for i, j, T, info in self._edges:
            # Open3D's edge (source, target, T) asks pose_target^-1 pose_source ~ T.
            graph.edges.append(reg.PoseGraphEdge(index[j], index[i], T, info, uncertain=False))
        option = reg.GlobalOptimizationOption(max_correspondence_distance=self.icp_distance_m,
                                              edge_prune_threshold=0.25, reference_node=0)
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                    reg.GlobalOptimizationConvergenceCriteria(), option)
        anchor = np.asarray(graph.nodes[0].pose)
        fix = invert(anchor)  # keep the first keyframe exactly where the initial pose put it
        for k, node in zip(self.keyframes, graph.nodes):
            k.correction = fix @ np.asarray(node.pose)
        self.optimisations += 1
