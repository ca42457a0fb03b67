"""Kinematics of the cell's arm from its URDF (pinocchio): link poses and link meshes.

The robot's model is known to the method (unlike the manipulated object's), so perception may
use it, e.g. to remove the arm's own points from a depth image. This module therefore lives
outside ``yodo.sim``: it reads only the URDF and joint positions.

Conventions: ``world_T_base`` places the URDF root in the world; every pose is a 4x4 float64
``world_T_<thing>``; joint positions are in pinocchio's order (the URDF's joint order for a
chain of revolute joints).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import trimesh

from yodo.errors import ArtifactError, YodoError
from yodo.robot.cell_urdf import kuka_iiwa_urdf


@dataclass(frozen=True)
class LinkMesh:
    """One geometry of a link: its mesh in the geometry's own frame, and where that frame sits."""

    name: str  # pinocchio geometry name, e.g. "lbr_iiwa_link_3_0"
    link: str  # the URDF link it belongs to
    mesh: trimesh.Trimesh


class RobotModel:
    """Forward kinematics of a fixed-base arm and the meshes of its links.

    geometry: "visual" (what a camera sees, the default) or "collision".
    """

    def __init__(self, urdf_path: str | None = None, *, world_T_base=None,
                 geometry: str = "visual"):
        import pinocchio as pin

        self._pin = pin
        urdf_path = urdf_path or kuka_iiwa_urdf()
        if not os.path.isfile(urdf_path):
            raise ArtifactError(f"robot URDF not found: {urdf_path}")
        kinds = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
        if geometry not in kinds:
            raise YodoError(f"geometry must be 'visual' or 'collision', got {geometry!r}")
        self.urdf_path = urdf_path
        self.model = pin.buildModelFromUrdf(urdf_path)
        self._data = self.model.createData()
        self._geom = pin.buildGeomFromUrdf(self.model, urdf_path, kinds[geometry],
                                           package_dirs=[os.path.dirname(urdf_path)])
        self._gdata = pin.GeometryData(self._geom)
        self.world_T_base = np.eye(4) if world_T_base is None else np.asarray(world_T_base,
                                                                              np.float64)
        self.links: list[LinkMesh] = []
        for g in self._geom.geometryObjects:
            try:
                mesh = trimesh.load(g.meshPath, force="mesh")
            except Exception as e:  # trimesh raises many types on a bad file
                raise ArtifactError(f"cannot read robot mesh {g.meshPath}: {e}") from e
            mesh.apply_scale(np.asarray(g.meshScale, np.float64))
            link = self.model.frames[g.parentFrame].name
            self.links.append(LinkMesh(g.name, link, mesh))

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def joint_names(self) -> list[str]:
        return [n for n in self.model.names[1:]]

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array(self.model.lowerPositionLimit), np.array(self.model.upperPositionLimit))

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, np.float64).reshape(-1)
        if q.shape != (self.nq,) or not np.isfinite(q).all():
            raise YodoError(f"joint positions: expected {self.nq} finite values, got {q.shape}")
        return q

    def frame_poses(self, q) -> dict[str, np.ndarray]:
        """world_T_frame of every URDF link (and joint frame), by name."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self._data, self._check_q(q))
        return {f.name: self.world_T_base @ self._data.oMf[i].homogeneous
                for i, f in enumerate(self.model.frames)}

    def link_pose(self, q, link: str) -> np.ndarray:
        """world_T_link of one URDF link."""
        if not self.model.existFrame(link):
            raise YodoError(f"unknown link {link!r}")
        pin = self._pin
        pin.framesForwardKinematics(self.model, self._data, self._check_q(q))
        return self.world_T_base @ self._data.oMf[self.model.getFrameId(link)].homogeneous

    def mesh_poses(self, q) -> list[np.ndarray]:
        """world_T_geometry of each entry of ``links``, in the same order."""
        pin = self._pin
        pin.forwardKinematics(self.model, self._data, self._check_q(q))
        pin.updateGeometryPlacements(self.model, self._data, self._geom, self._gdata)
        return [self.world_T_base @ self._gdata.oMg[i].homogeneous
                for i in range(len(self.links))]

    def posed_meshes(self, q) -> list[trimesh.Trimesh]:
        """The link meshes moved to their world poses at q (copies)."""
        return [lm.mesh.copy().apply_transform(T) for lm, T in zip(self.links, self.mesh_poses(q))]
