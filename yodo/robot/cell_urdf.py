"""The cell's robot as one URDF: the LBR iiwa 14, a passive compliance device, and a parallel gripper.

The arm comes from the URDF that ships in the pybullet wheel (read in place, never copied into
the repo). Below its flange (``lbr_iiwa_link_7``) this module appends:

- the compliance device, a passive spring-damper like the paper's: two lateral prismatic joints
  (``compliance_x``, ``compliance_y``) and two tilts (``compliance_rx``, ``compliance_ry``). The
  URDF only declares the joints; their stiffness and damping are simulator drive settings, and
  kinematics locks them at 0 (the device's rest state);
- a Robotiq Hand-E-like gripper body and two prismatic fingers (``finger_left``,
  ``finger_right``). A finger joint's value is the distance of that finger's inner pad from the
  gripper's centre plane, 0 (closed) to half the stroke;
- ``tcp``: a fixed frame between the fingertips' pads, at the middle of the pad height. Grasps,
  keyposes and IK targets are expressed for this frame. Its z axis points out of the gripper
  (along the fingers); the fingers close along its y axis.

The generated file lands in a cache directory keyed by its content, so SAPIEN (which needs a
file) and pinocchio read exactly the same model.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from yodo.io import atomic_write_text

ARM_JOINTS = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
COMPLIANCE_JOINTS = ("compliance_x", "compliance_y", "compliance_rx", "compliance_ry")
FINGER_JOINTS = ("finger_left", "finger_right")
FLANGE_LINK = "lbr_iiwa_link_7"
FLANGE_OFFSET_M = 0.045  # the media flange's face along link 7's z axis (end of its mesh)
GRIPPER_LINK = "gripper_base"
FINGER_LINKS = ("finger_left_link", "finger_right_link")
TCP_LINK = "tcp"


@dataclass(frozen=True)
class GripperSpec:
    """Dimensions of the compliance device and the Hand-E-like gripper (metres, kilograms)."""

    compliance_height_m: float = 0.04
    device_width_m: float = 0.07  # the device's housing, square across the flange
    device_mass_kg: float = 0.2
    compliance_lateral_range_m: float = 0.005
    compliance_tilt_range_rad: float = 0.1
    body_size_m: tuple[float, float, float] = (0.05, 0.09, 0.09)  # x, y (closing), z (length)
    body_mass_kg: float = 0.9
    stroke_m: float = 0.05  # full opening; each finger travels half of it
    finger_size_m: tuple[float, float, float] = (0.02, 0.008, 0.045)  # x, y (thickness), z
    finger_mass_kg: float = 0.05
    pad_height_m: float = 0.02  # the contact patch at the finger's tip

    @property
    def half_stroke_m(self) -> float:
        return self.stroke_m / 2

    @property
    def device_size_m(self) -> tuple[float, float, float]:
        return (self.device_width_m, self.device_width_m, self.compliance_height_m)

    @property
    def finger_joint_z_m(self) -> float:
        """Where the fingers' joints sit along the gripper body's z axis (its far face)."""
        return self.body_size_m[2]

    @property
    def tcp_z_m(self) -> float:
        """Where the TCP sits along the gripper body's z axis (the middle of the pads)."""
        return self.finger_joint_z_m + self.finger_size_m[2] - self.pad_height_m / 2

    @property
    def flange_to_tcp_m(self) -> float:
        """Distance from the flange face to the TCP along the flange's z axis (device at rest)."""
        return self.compliance_height_m + self.tcp_z_m


def kuka_iiwa_urdf() -> str:
    """The LBR iiwa 14 URDF that ships in the pybullet wheel (loaded in place, never copied)."""
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")


def _vec(*v: float) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _inertial(parent: ET.Element, boxes) -> None:
    """The inertial of solid axis-aligned boxes [(mass, size, centre)] (principal axes stay the
    link's)."""
    masses = np.array([m for m, _, _ in boxes], np.float64)
    centres = np.array([c for _, _, c in boxes], np.float64)
    com = masses @ centres / masses.sum()
    moments = np.zeros(3)
    for mass, (sx, sy, sz), centre in boxes:
        d = np.asarray(centre, np.float64) - com
        moments += mass / 12 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        moments += mass * (d @ d - d**2)
    inertial = ET.SubElement(parent, "inertial")
    ET.SubElement(inertial, "origin", xyz=_vec(*com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{masses.sum():.9g}")
    ixx, iyy, izz = moments
    ET.SubElement(inertial, "inertia", ixx=f"{ixx:.9g}", iyy=f"{iyy:.9g}", izz=f"{izz:.9g}",
                  ixy="0", ixz="0", iyz="0")


def _box_link(robot: ET.Element, name: str, boxes, *, visual: bool) -> None:
    """A link of solid boxes [(mass, size, centre)]."""
    link = ET.SubElement(robot, "link", name=name)
    _inertial(link, boxes)
    for _, size, centre in boxes:
        for tag in ("collision", "visual") if visual else ("collision",):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=_vec(*centre), rpy="0 0 0")
            ET.SubElement(ET.SubElement(el, "geometry"), "box", size=_vec(*size))


def _empty_link(robot: ET.Element, name: str, mass: float = 0.01) -> None:
    # PhysX needs a positive mass on every articulation link, even a frame-only one.
    _inertial(ET.SubElement(robot, "link", name=name), [(mass, (0.01, 0.01, 0.01), (0, 0, 0))])


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, *, xyz=(0, 0, 0),
           axis=(0, 0, 1), limits: tuple[float, float] | None = None, effort: float = 1000.0,
           velocity: float = 1.0) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_vec(*xyz), rpy="0 0 0")
    if kind != "fixed":
        ET.SubElement(joint, "axis", xyz=_vec(*axis))
        lo, hi = limits
        ET.SubElement(joint, "limit", lower=f"{lo:.9g}", upper=f"{hi:.9g}",
                      effort=f"{effort:.9g}", velocity=f"{velocity:.9g}")


PARTS = ("cell", "arm", "hand")


def cell_robot_xml(spec: GripperSpec | None = None, *, visual: bool = False,
                   part: str = "cell") -> str:
    """The URDF text of arm + compliance device + gripper (``part="cell"``), or of a part of it.

    visual=False strips every ``<visual>`` and ``<material>``: headless SAPIEN refuses to create
    render materials, and nothing here needs them (cameras ray-cast the collision meshes' twins).

    The simulator's parts (``yodo.sim.gripper`` says why two): ``"arm"`` stops at the flange;
    ``"hand"`` is the gripper on its own, rooted at ``gripper_base``, which also carries the
    device's housing (the device's joints are the simulator's, between flange and hand), and
    without the TCP frame.
    """
    if part not in PARTS:
        raise ValueError(f"unknown robot part {part!r}; known: {', '.join(PARTS)}")
    spec = spec or GripperSpec()
    h, bz = spec.compliance_height_m, spec.body_size_m[2]
    device = (spec.device_mass_kg, spec.device_size_m, (0, 0, h / 2))
    body = (spec.body_mass_kg, spec.body_size_m, (0, 0, bz / 2))
    if part == "hand":
        robot = ET.Element("robot", name="yodo_hande")
        _box_link(robot, GRIPPER_LINK, [(device[0], device[1], (0, 0, -h / 2)), body],
                  visual=visual)
        _add_fingers(robot, spec, visual=visual)
        ET.indent(robot)
        return ET.tostring(robot, encoding="unicode")

    arm_path = kuka_iiwa_urdf()
    robot = ET.parse(arm_path).getroot()
    mesh_dir = os.path.dirname(arm_path)
    for mesh in robot.iter("mesh"):
        mesh.set("filename", os.path.join(mesh_dir, mesh.get("filename")))
    if not visual:
        for parent in list(robot.iter()):
            for child in list(parent):
                if child.tag in ("visual", "material"):
                    parent.remove(child)
    robot.set("name", "yodo_iiwa_hande")
    if part == "cell":
        lat, tilt = spec.compliance_lateral_range_m, spec.compliance_tilt_range_rad
        # The device is a chain of four passive joints; only the last link carries its body.
        chain = [("compliance_x", "prismatic", (1, 0, 0), (-lat, lat)),
                 ("compliance_y", "prismatic", (0, 1, 0), (-lat, lat)),
                 ("compliance_rx", "revolute", (1, 0, 0), (-tilt, tilt)),
                 ("compliance_ry", "revolute", (0, 1, 0), (-tilt, tilt))]
        parent = FLANGE_LINK
        for i, (name, kind, axis, limits) in enumerate(chain):
            child = f"{name}_link"
            if i == len(chain) - 1:
                _box_link(robot, child, [device], visual=visual)
            else:
                _empty_link(robot, child)
            _joint(robot, name, kind, parent, child, axis=axis, limits=limits,
                   xyz=(0, 0, FLANGE_OFFSET_M) if i == 0 else (0, 0, 0))
            parent = child
        _box_link(robot, GRIPPER_LINK, [body], visual=visual)
        _joint(robot, "gripper_mount", "fixed", parent, GRIPPER_LINK, xyz=(0, 0, h))
        _add_fingers(robot, spec, visual=visual)
        _empty_link(robot, TCP_LINK)
        _joint(robot, "tcp_joint", "fixed", GRIPPER_LINK, TCP_LINK, xyz=(0, 0, spec.tcp_z_m))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


def _add_fingers(robot: ET.Element, spec: GripperSpec, *, visual: bool) -> None:
    fy, fz = spec.finger_size_m[1:]
    for name, link, sign in zip(FINGER_JOINTS, FINGER_LINKS, (1.0, -1.0)):
        # Joint value = the pad's distance from the centre plane, so the pad sits at the origin.
        _box_link(robot, link, [(spec.finger_mass_kg, spec.finger_size_m,
                                 (0, sign * fy / 2, fz / 2))], visual=visual)
        _joint(robot, name, "prismatic", GRIPPER_LINK, link, xyz=(0, 0, spec.finger_joint_z_m),
               axis=(0, sign, 0), limits=(0.0, spec.half_stroke_m), effort=200.0, velocity=0.2)


def _cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "yodo", "robot")


def cell_robot_urdf(spec: GripperSpec | None = None, *, visual: bool = False,
                    part: str = "cell") -> str:
    """Path of the generated URDF (written once per distinct content)."""
    text = cell_robot_xml(spec, visual=visual, part=part)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = os.path.join(_cache_dir(), f"iiwa_hande_{digest}.urdf")
    if not os.path.isfile(path):
        atomic_write_text(path, text)
    return path
