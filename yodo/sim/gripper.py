"""The compliance device and the gripper in SAPIEN: a hand articulation on a D6 joint below the flange.

The URDF of the cell (``yodo.robot.cell_urdf``) models device and gripper as links of the arm's
chain, and kinematics, planning and the camera read them from there. The simulator splits the
chain at the flange: PhysX solves an articulation in reduced coordinates at a cost that follows
its link count, at every solver iteration, and the URDF's chain below the flange is 8 links
(four passive joints, the gripper body, two fingers, the TCP frame). So the simulated robot is

- the arm: the URDF's ``"arm"`` part, 8 links to the flange (``yodo.sim.cell``);
- the hand: the URDF's ``"hand"`` part, a free articulation of 3 links: ``gripper_base``
  (which also carries the device's housing) and two prismatic fingers, each driven by a
  force-limited spring to the commanded opening (``yodo.sim.cell`` says why a spring);
- the compliance device: one D6 joint from the flange face to ``gripper_base``, with the motions
  of the URDF's four joints, lateral x and y within +-``compliance_lateral_range_m`` and tilts
  about x and y, none along or about the flange's axis, and spring-damper drives towards rest.

The fingers stay joints of an articulation: as separate bodies on D6 joints they were cheaper
still (holding a gear in the air, 0.74 ms a control step against 1.0), but the drives' damping
then left 3 N of a 20 N grip unbalanced (0.9 N as articulation joints, ``yodo.sim.cell``), and
the iterative solver let the fingers splay by 10 mrad under the grip.

Readings follow the URDF's joint conventions, so ``full_qpos`` drives ``RobotModel`` and the
camera as the single articulation's 13 joints did.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from yodo.robot.cell_urdf import (FINGER_JOINTS, FINGER_LINKS, FLANGE_OFFSET_M, GRIPPER_LINK,
                                  TCP_LINK, GripperSpec, cell_robot_urdf)
from yodo.sim import contact_groups

if TYPE_CHECKING:
    from yodo.sim.cell import CellConfig

# A D6 joint's own x axis is its prismatic or twist axis. The device's joint frame maps it onto
# the flange's z axis (locked) and its y, z axes onto the flange's x, y (lateral and tilt).
_DEVICE_AXES = sapien.Pose(q=Rotation.from_matrix([[0, 1, 0], [0, 0, 1], [1, 0, 0]]).as_quat()[[3, 0, 1, 2]])
_FLANGE_FACE = sapien.Pose([0, 0, FLANGE_OFFSET_M])  # the device's pivot, in the flange's frame


class Gripper:
    """Device, gripper body and fingers of one cell, built on the arm's flange link."""

    def __init__(self, scene: sapien.Scene, flange, spec: GripperSpec, cell: CellConfig):
        self.spec = spec
        self._flange = flange
        loader = scene.create_urdf_loader()
        loader.fix_root_link = False
        self.hand = loader.load(cell_robot_urdf(spec, part="hand"))
        self.hand.name = "hand"
        links = {link.name: link for link in self.hand.links}
        self.body = links[GRIPPER_LINK]
        self.fingers = [links[name] for name in FINGER_LINKS]
        # The arm's ignore and id groups: ManiSkill drops the robot's self-collisions by them,
        # and the gripper's links never touched the arm's or each other in one chain either.
        ignore = flange.collision_shapes[0].get_collision_groups()[2:]
        pad = sapien.physx.PhysxMaterial(cell.pad_friction, cell.pad_friction, 0.0)
        for link in self.hand.links:
            link.disable_gravity = True  # the robot's own weight is the controller's
            for shape in link.collision_shapes:
                shape.set_collision_groups([1, 1, *ignore])
        for finger in self.fingers:
            for shape in finger.collision_shapes:
                shape.physical_material = pad
                shape.patch_radius, shape.min_patch_radius = 0.005, 0.002
            contact_groups.assign(finger.collision_shapes, "finger")
        self.hand.set_solver_position_iterations(cell.arm_solver_position_iterations)
        joints = {j.name: j for j in self.hand.active_joints}
        self.finger_joints = [joints[name] for name in FINGER_JOINTS]
        for joint in self.finger_joints:
            joint.set_drive_properties(cell.gripper_stiffness, cell.gripper_damping,
                                       cell.gripper_force_limit_n)

        h = spec.compliance_height_m
        self.device = sapien.physx.PhysxDriveComponent(self.body)
        self.device.parent = flange
        self.device.pose_in_parent = _FLANGE_FACE * _DEVICE_AXES
        self.device.pose_in_child = sapien.Pose([0, 0, -h]) * _DEVICE_AXES
        self.body.entity.add_component(self.device)
        lat = spec.compliance_lateral_range_m
        self.device.set_limit_x(0.0, 0.0)
        self.device.set_limit_y(-lat, lat)
        self.device.set_limit_z(-lat, lat)
        self.device.set_limit_twist(0.0, 0.0)
        # SAPIEN 3.0's D6 joints leave both swings free (they take swing limits but no motion
        # type), so the device's tilt range is not enforced: its springs alone hold the tilt.
        # Reaching the range (0.1 rad) takes 30 N m, far beyond any contact in these tasks.
        for axis in ("y", "z"):
            getattr(self.device, f"set_drive_property_{axis}")(
                cell.compliance_lateral_stiffness, cell.compliance_lateral_damping, 1e4)
        self.device.set_drive_property_swing(cell.compliance_tilt_stiffness,
                                             cell.compliance_tilt_damping, 1e4)
        self.device.set_drive_target(sapien.Pose())
        self._opening_target = spec.half_stroke_m
        self.set_opening_target(spec.half_stroke_m)

    # Commands -------------------------------------------------------------------------------
    def set_opening_target(self, opening_half_m: float) -> None:
        """Both fingers' target: the pads' distance from the centre plane (wakes the cell)."""
        self._opening_target = float(opening_half_m)
        for joint in self.finger_joints:
            joint.set_drive_target(self._opening_target)

    @property
    def opening_target(self) -> float:
        return self._opening_target

    def place(self, opening_half_m: float) -> None:
        """Put the device at rest on the flange where it is now, fingers at an opening, at rest
        (after the arm's joints are set: a reset)."""
        self.hand.root_pose = self._flange.entity_pose * sapien.Pose(
            [0, 0, FLANGE_OFFSET_M + self.spec.compliance_height_m])
        self.hand.qpos = np.full(len(FINGER_JOINTS), opening_half_m, np.float32)
        self.hand.qvel = np.zeros(len(FINGER_JOINTS), np.float32)
        self.hand.root_linear_velocity = np.zeros(3, np.float32)
        self.hand.root_angular_velocity = np.zeros(3, np.float32)
        self.set_opening_target(opening_half_m)

    # Readings, in the URDF's joint conventions -------------------------------------------------
    def finger_qpos(self) -> np.ndarray:
        return np.asarray(self.hand.qpos, np.float64)

    def compliance_qpos(self) -> np.ndarray:
        """(x, y, rx, ry) of the URDF's compliance joints: the gripper's pose on the flange face
        as a lateral shift, then a tilt about x, then one about y."""
        face = self._flange.entity_pose * _FLANGE_FACE
        rel = (face.inv() * self.body.entity_pose
               * sapien.Pose([0, 0, -self.spec.compliance_height_m]))
        # Intrinsic XYZ angles of R = Rx(rx) Ry(ry) Rz: R[0, 2] = sin ry, and rx from R's last
        # column (scipy's as_euler cost a third of a gym step's observation).
        R = rel.to_transformation_matrix()
        rx = math.atan2(-R[1, 2], R[2, 2])
        ry = math.asin(max(-1.0, min(1.0, float(R[0, 2]))))
        return np.array([rel.p[0], rel.p[1], rx, ry], np.float64)

    def finger_qvel(self) -> np.ndarray:
        return np.asarray(self.hand.qvel, np.float64)

    def tcp_pose(self) -> sapien.Pose:
        return self.body.entity_pose * sapien.Pose([0, 0, self.spec.tcp_z_m])

    def frame_pose(self, name: str) -> np.ndarray | None:
        """World pose (4x4) of the URDF frame ``name`` if it belongs to the gripper, else None."""
        if name == GRIPPER_LINK:
            return self.body.entity_pose.to_transformation_matrix()
        if name == TCP_LINK:
            return self.tcp_pose().to_transformation_matrix()
        if name in FINGER_LINKS:
            return self.fingers[FINGER_LINKS.index(name)].entity_pose.to_transformation_matrix()
        return None

    @property
    def bodies(self) -> dict:
        """Every PhysX body of the gripper, by its URDF link name."""
        return {GRIPPER_LINK: self.body, **dict(zip(FINGER_LINKS, self.fingers))}
