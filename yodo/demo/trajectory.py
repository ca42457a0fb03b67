"""A parsed demonstration's trajectory in the receptacle frame: the keypose and the sub-goals
(paper Sec. IV and the appendix's discretisation).

- keypose: the first pose whose object, posed there, comes within ``keypose_distance_m`` of the
  receptacle (the distance from the object's model points to the receptacle's surface);
- sub-goals: from the keypose on, a pose is kept when it is at least ``step_mm`` or ``step_deg``
  from the last kept one; the last pose is always kept. Rotations are compared modulo the
  object's symmetry (about its axis for the categories here), as a spin about it is no motion.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
import trimesh

from yodo.errors import YodoError
from yodo.perception.cloud import rotation_angle_deg, z_axis_angle_deg


def rotation_distance_deg(Ra: np.ndarray, Rb: np.ndarray, symmetric_axis: bool,
                          flip: bool = False) -> float:
    """The angle between two orientations; with symmetric_axis, between their z axes only
    (unsigned with flip)."""
    if symmetric_axis:
        return z_axis_angle_deg(Ra, Rb, flip)
    return rotation_angle_deg(Ra.T @ Rb)


class ReceptacleDistance:
    """Signed distance to the receptacle's surface (positive outside), in its own frame: the
    least over its parts' meshes."""

    def __init__(self, *meshes: trimesh.Trimesh):
        self._scenes = []
        for mesh in meshes:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                                o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
            self._scenes.append(scene)

    @classmethod
    def of(cls, receptacle: dict, mesh: trimesh.Trimesh) -> "ReceptacleDistance":
        """The receptacle as its CAD model has it (its manifest entry and mesh): a tray with its
        spring at rest, which the cell pressing it is inside of."""
        from yodo.assets.receptacles import spring_at_rest

        spring = receptacle.get("params", {}).get("spring")
        return cls(mesh, spring_at_rest(spring)) if spring else cls(mesh)

    def __call__(self, points_rec: np.ndarray) -> np.ndarray:
        q = o3d.core.Tensor(np.asarray(points_rec, np.float32))
        return np.min([s.compute_signed_distance(q).numpy() for s in self._scenes],
                      axis=0).astype(np.float64)


def _posed(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ T[:3, :3].T + T[:3, 3]


def keypose_index(rec_T_obj: np.ndarray, model_points: np.ndarray, distance: ReceptacleDistance,
                  keypose_distance_m: float) -> int:
    """Index of the first pose whose object comes within keypose_distance_m of the receptacle."""
    for i, T in enumerate(rec_T_obj):
        if distance(_posed(T, model_points)).min() <= keypose_distance_m:
            return i
    raise YodoError(f"the demonstrated object never comes within {keypose_distance_m * 100:.1f} "
                    f"cm of the receptacle: no keypose")


def discretise(rec_T_obj: np.ndarray, start: int, *, step_mm: float, step_deg: float,
               symmetric_axis: bool, origin=np.zeros(3)) -> list[int]:
    """Indices of the sub-goals from start on (see the module docstring). Positions are of the
    point ``origin`` (object frame), e.g. the box centre, which no symmetry moves."""
    o = np.asarray(origin, np.float64)
    kept = [start]
    for i in range(start + 1, len(rec_T_obj)):
        a, b = rec_T_obj[kept[-1]], rec_T_obj[i]
        moved_mm = np.linalg.norm(_posed(a, o[None]) - _posed(b, o[None])) * 1e3
        turned = rotation_distance_deg(a[:3, :3], b[:3, :3], symmetric_axis)
        if moved_mm >= step_mm or turned >= step_deg:
            kept.append(i)
    if kept[-1] != len(rec_T_obj) - 1:
        kept.append(len(rec_T_obj) - 1)
    return kept
