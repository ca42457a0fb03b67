"""A demonstrator's hand: a body of its own in the cell, seen by the camera, that is not the robot.

The hand is a palm box and five finger capsules, about an adult's size, built around a pinch:
in the grip frame G, the thumb and index fingertips touch the object from -y and +y, the palm
sits behind and above (+z, -x), the other three fingers curl above the object. It is seen
(`YodoTaskEnv.extra_visuals`) and occludes the object, and the robot self-filter knows nothing
of it, as the paper's videos of a person's hand.

Physically it is kinematic and has no collision shapes of its own (a person's fingers give
way; the object, which does collide, is what meets the receptacle). It holds the object through
a compliant 6-DoF joint (a PhysX drive), so contact with the receptacle pushes the object back
as a wrist would, and letting go is switching the joint off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
import trimesh

from yodo.sim.camera import sapien_pose_matrix


@dataclass
class HandConfig:
    finger_radius_m: float = 0.008
    palm_size_m: tuple[float, float, float] = (0.085, 0.075, 0.025)
    # The grip as a wrist holds it: N/m and N m/rad, with dampers. A 30 g gear sags 0.2 mm.
    lateral_stiffness: float = 1500.0
    lateral_damping: float = 20.0
    tilt_stiffness: float = 3.0
    tilt_damping: float = 0.04


def _capsule(a, b, radius: float) -> trimesh.Trimesh:
    """A capsule whose axis runs from a to b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[8, 8])
    z = (b - a) / length
    T = trimesh.geometry.align_vectors([0, 0, 1], z)
    T[:3, 3] = (a + b) / 2
    mesh.apply_transform(T)
    return mesh


def hand_mesh(width_m: float, depth_m: float, top_m: float,
              cfg: HandConfig | None = None) -> trimesh.Trimesh:
    """The hand in its grip frame, pinching an object width_m across (along y) and depth_m deep
    (along x), whose top is top_m above the grip's origin."""
    cfg = cfg or HandConfig()
    r = cfg.finger_radius_m
    px, py, pz = cfg.palm_size_m
    tip = width_m / 2 + r
    # Behind the object (-x) and above it, the wrist further back: the thumb and index finger
    # reach forward and down to the pinch, the other fingers curl over the object's back edge.
    back = -depth_m / 2 - 0.008
    palm_z = top_m + 0.02 + pz / 2
    knuckle = max(tip, py / 2 - r)
    palm = trimesh.creation.box((px, py, pz))
    palm.apply_translation((back - px / 2, 0.0, palm_z))
    parts = [palm,
             _capsule((0.0, tip, 0.0), (back, knuckle, palm_z - pz / 2), r),  # index
             _capsule((0.0, -tip, 0.0), (back - 0.02, -knuckle - r, palm_z - pz / 2), r * 1.1)]
    for y in (0.012, -0.008, -0.026):  # middle, ring, little
        parts.append(_capsule((back, y, palm_z - pz / 2), (back + 0.006, y, top_m + r + 0.004),
                              r * 0.95))
    return trimesh.util.concatenate(parts)


class DemoHand:
    """The hand in one episode's scene: `grasp()` the object where the hand is, `move_to()` per
    control step, `release()`."""

    def __init__(self, scene: sapien.Scene, object_actor, mesh: trimesh.Trimesh,
                 cfg: HandConfig | None = None):
        self.cfg = cfg or HandConfig()
        self.mesh = mesh
        self._scene = scene
        self._object = object_actor
        body = sapien.physx.PhysxRigidDynamicComponent()
        body.kinematic = True
        body.mass = 0.4
        self.entity = sapien.Entity()
        self.entity.name = "demo_hand"
        self.entity.add_component(body)
        scene.add_entity(self.entity)
        self._body = body
        self._drive = None

    @property
    def pose(self) -> np.ndarray:
        """world_T_grip"""
        return sapien_pose_matrix(self.entity)

    def place(self, world_T_grip: np.ndarray) -> None:
        self.entity.pose = sapien.Pose(np.asarray(world_T_grip, np.float64))
        self._target = np.asarray(world_T_grip, np.float64)

    def move_to(self, world_T_grip: np.ndarray) -> None:
        """The hand's pose at the end of the next physics step (kinematic: PhysX moves it there
        and pushes what it holds)."""
        self._body.set_kinematic_target(sapien.Pose(np.asarray(world_T_grip, np.float64)))

    @property
    def holding(self) -> bool:
        return self._drive is not None

    def grasp(self) -> None:
        """Hold the object as it lies relative to the hand now."""
        grip_T_obj = np.linalg.inv(self.pose) @ sapien_pose_matrix(self._object)
        c = self.cfg
        drive = self._scene.create_drive(self._body, sapien.Pose(grip_T_obj), self._object,
                                         sapien.Pose())
        for setter in (drive.set_drive_property_x, drive.set_drive_property_y,
                       drive.set_drive_property_z):
            setter(c.lateral_stiffness, c.lateral_damping)
        for setter in (drive.set_drive_property_twist, drive.set_drive_property_swing):
            setter(c.tilt_stiffness, c.tilt_damping)
        drive.set_drive_target(sapien.Pose())
        self._drive = drive

    def release(self) -> None:
        if self._drive is not None:
            for setter in (self._drive.set_drive_property_x, self._drive.set_drive_property_y,
                           self._drive.set_drive_property_z, self._drive.set_drive_property_twist,
                           self._drive.set_drive_property_swing):
                setter(0.0, 0.0)
            self._drive.disable()
            self._drive = None
            # A body asleep in the hand would stay in the air once the joint is gone.
            self._object.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent).wake_up()
