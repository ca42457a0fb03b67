"""Kinematics of the cell's robot from its URDF (pinocchio): link poses, meshes, Jacobians, IK.

The robot's model is known to the method (unlike the manipulated object's), so perception may
use it, e.g. to remove the arm's own points from a depth image, and the policy plans with it.
This module therefore lives outside ``yodo.sim``: it reads only the URDF and joint positions.

Two models:

- ``RobotModel``: every joint of a URDF (the bare iiwa by default, or the cell's 13 joints) and
  the meshes of its links;
- ``ArmModel``: the cell's robot as the policy commands it, the 7 arm joints only. The passive
  compliance joints are locked at their rest value (0) and the fingers at a given opening, by
  pinocchio's ``buildReducedModel``; the gripper's bodies become rigid parts of the flange.

Conventions: ``world_T_base`` places the URDF root in the world; every pose is a 4x4 float64
``world_T_<thing>``; joint positions are float64 vectors in pinocchio's order (the URDF's joint
order for a chain of revolute joints). Jacobians are LOCAL_WORLD_ALIGNED: rows [v; w], the
linear velocity of the frame's origin and the angular velocity, both in world axes.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from yodo.errors import ArtifactError, YodoError
from yodo.robot.cell_urdf import (ARM_JOINTS, COMPLIANCE_JOINTS, FINGER_JOINTS, TCP_LINK,
                                  GripperSpec, cell_robot_urdf, kuka_iiwa_urdf)

# LBR iiwa 14 R820 datasheet joint speeds (deg/s 85, 85, 100, 75, 130, 135, 135); the
# pybullet URDF's velocity="10" is not the robot's.
IIWA14_MAX_VELOCITY_RAD_S = np.radians([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0])
# KUKA publishes no acceleration limits; this is a conservative value for smooth, PD-tracked
# position control in simulation, not a hardware figure.
IIWA14_MAX_ACCELERATION_RAD_S2 = np.full(7, 3.0)


@dataclass(frozen=True)
class LinkMesh:
    """One geometry of a link: its mesh in the geometry's own frame, and where that frame sits."""

    name: str  # pinocchio geometry name, e.g. "lbr_iiwa_link_3_0"
    link: str  # the URDF link it belongs to
    mesh: trimesh.Trimesh


def geometry_mesh(geometry_object) -> trimesh.Trimesh:
    """A pinocchio GeometryObject's shape as a trimesh in the geometry's frame.

    URDF primitives arrive as coal shapes (the cell's gripper is made of boxes), meshes as files.
    """
    import coal

    shape = geometry_object.geometry
    if isinstance(shape, coal.Box):
        return trimesh.creation.box(extents=2 * np.asarray(shape.halfSide, np.float64))
    if isinstance(shape, coal.Cylinder):
        return trimesh.creation.cylinder(radius=shape.radius, height=2 * shape.halfLength)
    if isinstance(shape, coal.Sphere):
        return trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    if isinstance(shape, coal.Capsule):
        return trimesh.creation.capsule(height=2 * shape.halfLength, radius=shape.radius)
    try:
        mesh = trimesh.load(geometry_object.meshPath, force="mesh")
    except Exception as e:  # trimesh raises many types on a bad file
        raise ArtifactError(f"cannot read robot mesh {geometry_object.meshPath}: {e}") from e
    return mesh.apply_scale(np.asarray(geometry_object.meshScale, np.float64))


_EYE3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def as_pose(T, what: str = "pose") -> np.ndarray:
    """A 4x4 finite rigid transform as float64, or a YodoError naming ``what``."""
    T = np.asarray(T, np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise YodoError(f"{what}: expected a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    # np.allclose's tolerances, written out: every IK query passes here, allclose is slow.
    rotation_off = np.abs(R.T @ R - _EYE3) - (1e-6 + 1e-5 * _EYE3)
    row_off = np.abs(T[3] - _LAST_ROW) - (1e-8 + 1e-5 * _LAST_ROW)
    if rotation_off.max() > 0 or row_off.max() > 0:
        raise YodoError(f"{what}: not a rigid transform (rotation not orthonormal)")
    return T


class RobotModel:
    """Forward kinematics of a fixed-base robot and the meshes of its links.

    urdf_path: any URDF, by default the bare iiwa; ``cell_robot_urdf()`` gives the cell's robot.
    geometry: "visual" (what a camera sees, the default) or "collision".
    """

    def __init__(self, urdf_path: str | None = None, *, world_T_base=None,
                 geometry: str = "visual"):
        urdf_path = urdf_path or kuka_iiwa_urdf()
        model, geom = _load(urdf_path, geometry)
        self._setup(urdf_path, model, geom, world_T_base)

    def _setup(self, urdf_path: str, model, geom, world_T_base) -> None:
        import pinocchio as pin

        self._pin = pin
        self.urdf_path = urdf_path
        self.model = model
        self._q_shape = (int(model.nq),)
        self._data = model.createData()
        self._geom = geom
        self._gdata = pin.GeometryData(geom)
        self.world_T_base = (np.eye(4) if world_T_base is None
                             else as_pose(world_T_base, "world_T_base"))
        self.links: list[LinkMesh] = [
            LinkMesh(g.name, model.frames[g.parentFrame].name, geometry_mesh(g))
            for g in geom.geometryObjects]

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def joint_names(self) -> list[str]:
        return [n for n in self.model.names[1:]]

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array(self.model.lowerPositionLimit), np.array(self.model.upperPositionLimit))

    def check_q(self, q) -> np.ndarray:
        """q as a float64 vector of nq finite values, or a YodoError."""
        q = np.asarray(q, np.float64).reshape(-1)
        if q.shape != self._q_shape:
            raise YodoError(f"joint positions: expected {self.nq} values, got shape {q.shape}")
        # One sum instead of isfinite().all(): planners call this per collision check, and a
        # NaN or infinity anywhere makes the sum non-finite.
        if not math.isfinite(q.sum()):
            raise YodoError(f"joint positions: not finite: {q}")
        return q

    def _frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise YodoError(f"unknown link or frame {frame!r}")
        return self.model.getFrameId(frame)

    def frame_poses(self, q) -> dict[str, np.ndarray]:
        """world_T_frame of every URDF link (and joint frame), by name."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self._data, self.check_q(q))
        return {f.name: self.world_T_base @ self._data.oMf[i].homogeneous
                for i, f in enumerate(self.model.frames)}

    def link_pose(self, q, link: str) -> np.ndarray:
        """world_T_link of one URDF link (or any pinocchio frame, e.g. ``tcp``)."""
        fid = self._frame_id(link)
        pin = self._pin
        pin.framesForwardKinematics(self.model, self._data, self.check_q(q))
        return self.world_T_base @ self._data.oMf[fid].homogeneous

    def mesh_poses(self, q) -> list[np.ndarray]:
        """world_T_geometry of each entry of ``links``, in the same order."""
        pin = self._pin
        pin.forwardKinematics(self.model, self._data, self.check_q(q))
        pin.updateGeometryPlacements(self.model, self._data, self._geom, self._gdata)
        return [self.world_T_base @ self._gdata.oMg[i].homogeneous
                for i in range(len(self.links))]

    def posed_meshes(self, q) -> list[trimesh.Trimesh]:
        """The link meshes moved to their world poses at q (copies)."""
        return [lm.mesh.copy().apply_transform(T) for lm, T in zip(self.links, self.mesh_poses(q))]


def _load(urdf_path: str, geometry: str):
    """(pinocchio Model, GeometryModel of the given kind) of a URDF."""
    import pinocchio as pin

    if not os.path.isfile(urdf_path):
        raise ArtifactError(f"robot URDF not found: {urdf_path}")
    kinds = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
    if geometry not in kinds:
        raise YodoError(f"geometry must be 'visual' or 'collision', got {geometry!r}")
    model = pin.buildModelFromUrdf(urdf_path)
    geom = pin.buildGeomFromUrdf(model, urdf_path, kinds[geometry],
                                 package_dirs=[os.path.dirname(urdf_path)])
    return model, geom


@dataclass(frozen=True)
class IKResult:
    """Outcome of an IK query. On failure, q is the best configuration found (least error)."""

    q: np.ndarray
    success: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int  # damped least-squares steps over all attempts
    attempts: int  # starts tried: the seed configuration, then random restarts


@dataclass(frozen=True)
class IKConfig:
    """Damped least-squares IK settings (pinocchio's CLIK scheme, with projection onto limits)."""

    position_tolerance_m: float = 1e-4
    rotation_tolerance_rad: float = 1e-3
    max_iterations: int = 100  # per attempt
    restarts: int = 30  # random restarts after the seeded attempt
    damping: float = 1e-4  # lambda^2 in (J J^T + lambda^2 I): bounded steps near singularities
    max_step_rad: float = 0.4  # per iteration, so one step cannot jump across the workspace
    # An attempt that shrinks its error by less than this factor over `stall_window` iterations
    # is stuck (a joint limit or a local minimum): restarting is cheaper than waiting.
    stall_ratio: float = 0.9
    stall_window: int = 15

    def __post_init__(self):
        for name in ("position_tolerance_m", "rotation_tolerance_rad", "damping", "max_step_rad"):
            if not getattr(self, name) > 0:
                raise YodoError(f"IKConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.max_iterations < 1 or self.restarts < 0 or self.stall_window < 1:
            raise YodoError("IKConfig: max_iterations >= 1, restarts >= 0, stall_window >= 1")


class ArmModel(RobotModel):
    """The cell's robot as the policy commands it: the 7 arm joints, everything else locked.

    spec: the gripper's dimensions (``cell_urdf.GripperSpec``); the URDF is generated from it.
    gripper_opening_m: gap between the finger pads the fingers are locked at, 0..spec.stroke_m
      (default: fully open, the widest the gripper gets, so collision checks are conservative
      for an empty gripper). Each finger joint sits at half of it.
    geometry: which meshes ``links`` holds ("collision" by default: the cell's URDF has no
      visuals unless generated with them). The collision checker always reads the collision
      geometry, from ``collision_model``.
    """

    def __init__(self, spec: GripperSpec | None = None, *, world_T_base=None,
                 gripper_opening_m: float | None = None, geometry: str = "collision"):
        import pinocchio as pin

        self.spec = spec or GripperSpec()
        opening = self.spec.stroke_m if gripper_opening_m is None else float(gripper_opening_m)
        if not 0.0 <= opening <= self.spec.stroke_m:
            raise YodoError(f"gripper_opening_m must be in [0, {self.spec.stroke_m}], "
                            f"got {opening}")
        self.gripper_opening_m = opening
        urdf_path = cell_robot_urdf(self.spec, visual=geometry == "visual")
        full, geom = _load(urdf_path, geometry)
        _, collision = _load(urdf_path, "collision")
        q_locked = pin.neutral(full)
        for name in COMPLIANCE_JOINTS:
            q_locked[full.idx_qs[full.getJointId(name)]] = 0.0
        for name in FINGER_JOINTS:
            q_locked[full.idx_qs[full.getJointId(name)]] = opening / 2
        locked = [full.getJointId(n) for n in (*COMPLIANCE_JOINTS, *FINGER_JOINTS)]
        model, (geom, collision) = pin.buildReducedModel(full, [geom, collision], locked, q_locked)
        if tuple(model.names[1:]) != ARM_JOINTS:
            raise ArtifactError(f"{urdf_path}: expected arm joints {ARM_JOINTS}, "
                                f"got {tuple(model.names[1:])}")
        self.collision_model = collision
        self._setup(urdf_path, model, geom, world_T_base)

    @property
    def neutral(self) -> np.ndarray:
        """The all-zero configuration: the arm stands straight up, clear of itself."""
        return np.zeros(self.nq)

    @property
    def velocity_limits(self) -> np.ndarray:
        return IIWA14_MAX_VELOCITY_RAD_S.copy()

    @property
    def acceleration_limits(self) -> np.ndarray:
        return IIWA14_MAX_ACCELERATION_RAD_S2.copy()

    def within_limits(self, q, room_rad: float = 0.0) -> bool:
        """Whether joints q stay more than room_rad inside every joint limit."""
        lo, hi = self.joint_limits
        return bool(np.all(q > lo + room_rad) and np.all(q < hi - room_rad))

    def fk(self, q, frame: str = TCP_LINK) -> np.ndarray:
        """world_T_frame at q; the TCP by default."""
        return self.link_pose(q, frame)

    def jacobian(self, q, frame: str = TCP_LINK) -> np.ndarray:
        """6 x 7 frame Jacobian, LOCAL_WORLD_ALIGNED in world axes: rows [v; w]."""
        pin = self._pin
        fid = self._frame_id(frame)
        J = pin.computeFrameJacobian(self.model, self._data, self.check_q(q), fid,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        R = self.world_T_base[:3, :3]
        return np.vstack([R @ J[:3], R @ J[3:]])

    def ik(self, world_T_target, *, frame: str = TCP_LINK, q_seed=None, seed: int = 0,
           config: IKConfig | None = None,
           accept: Callable[[np.ndarray], bool] | None = None) -> IKResult:
        """Joint positions that put ``frame`` at ``world_T_target``, within the joint limits.

        The first attempt starts at q_seed (default: the neutral pose), the others at uniform
        random configurations drawn from ``np.random.default_rng(seed)``, so a query is
        deterministic. accept: an extra test a converged solution must pass (e.g. collision
        free); rejected solutions count as failed attempts. An unreachable target is a result
        with success=False, never an exception.
        """
        pin = self._pin
        cfg = config or IKConfig()
        fid = self._frame_id(frame)
        base_T_target = np.linalg.inv(self.world_T_base) @ as_pose(world_T_target, "IK target")
        target = pin.SE3(base_T_target[:3, :3], base_T_target[:3, 3])
        lo, hi = self.joint_limits
        rng = np.random.default_rng(seed)
        first = self.neutral if q_seed is None else np.clip(self.check_q(q_seed), lo, hi)
        best = (np.inf, first, np.inf, np.inf)  # (score, q, position error, rotation error)
        iterations = 0
        for attempt in range(cfg.restarts + 1):
            q = first.copy() if attempt == 0 else rng.uniform(lo, hi)
            q, pos_err, rot_err, steps = self._dls(q, fid, target, cfg, lo, hi)
            iterations += steps
            converged = pos_err < cfg.position_tolerance_m and rot_err < cfg.rotation_tolerance_rad
            if converged and (accept is None or accept(q)):
                return IKResult(q, True, pos_err, rot_err, iterations, attempt + 1)
            score = pos_err / cfg.position_tolerance_m + rot_err / cfg.rotation_tolerance_rad
            if score < best[0]:
                best = (score, q, pos_err, rot_err)
        return IKResult(best[1], False, best[2], best[3], iterations, cfg.restarts + 1)

    def _dls(self, q, fid, target, cfg: IKConfig, lo, hi):
        """One damped least-squares descent from q: (q, position error, rotation error, steps).

        Written for the interpreter's sake (LAPACK's SPD solve, no temporaries it can avoid):
        policies and planners run thousands of these steps an episode.
        """
        from scipy.linalg.lapack import dposv

        pin = self._pin
        model, data = self.model, self._data
        damping = cfg.damping * np.eye(6)
        history = []
        for step in range(1, cfg.max_iterations + 1):
            pin.forwardKinematics(model, data, q)
            frame_M_target = pin.updateFramePlacement(model, data, fid).actInv(target)
            err = pin.log6(frame_M_target).vector  # twist taking the frame to the target, local
            t, w = frame_M_target.translation, err[3:]
            pos_err, rot_err = math.sqrt(t @ t), math.sqrt(w @ w)
            if pos_err < cfg.position_tolerance_m and rot_err < cfg.rotation_tolerance_rad:
                return q, pos_err, rot_err, step - 1
            history.append(pos_err + rot_err)
            if (len(history) > cfg.stall_window
                    and history[-1] > cfg.stall_ratio * history[-1 - cfg.stall_window]):
                break
            J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
            J = pin.Jlog6(frame_M_target.inverse()) @ J  # d log6 / dq of the frame-to-target error
            _, x, info = dposv(J @ J.T + damping, err)  # J J^T + damping is SPD
            dq = J.T @ (x if info == 0 else np.linalg.solve(J @ J.T + damping, err))
            scale = max(dq.max(), -dq.min()) / cfg.max_step_rad
            q = np.minimum(np.maximum(q + (dq / scale if scale > 1 else dq), lo), hi)
        pin.forwardKinematics(model, data, q)
        frame_M_target = pin.updateFramePlacement(model, data, fid).actInv(target)
        return (q, float(np.linalg.norm(frame_M_target.translation)),
                float(np.linalg.norm(pin.log3(frame_M_target.rotation))), step)


@functools.lru_cache(maxsize=4)
def shared_arm_model(spec: GripperSpec | None = None) -> ArmModel:
    """One kinematic model per gripper, shared by every episode's policy, oracle and gym
    controller: loading the URDF and hulling the links for the collision checker cost more
    than planning an episode's motions."""
    return ArmModel(spec or GripperSpec())
