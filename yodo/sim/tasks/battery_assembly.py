"""YODO-BatteryAssembly-v1: press a battery into a receptacle with a spring on one end (Sec. V-D).

The spring is an axial spring with lateral bending compliance: a light plate (the spring's free
end) is held to the receptacle's -x inner wall by a 6-DoF PhysX drive, stiff along nothing but
springy along every axis. Its axial stiffness is the spring rate from the manifest; its lateral
and bending stiffnesses are far lower, as for a coil spring, so a battery pushed in at an angle
squeezes the spring sideways and the plate shows it.

Success, after release and settling: the whole cell lies inside the receptacle (axis within 10
degrees of the receptacle's long axis, every bounding-box corner within the inner walls and
above the floor, resting on the floor), its negative end at the spring (the other way round it
is "reversed"), the spring is compressed along its axis by at least ``MIN_COMPRESSION_M``,
and the plate is neither displaced sideways by more than ``SPRING_LATERAL_LIMIT_M`` nor tilted
more than ``SPRING_TILT_LIMIT_DEG``.
"""

from __future__ import annotations

import math

import numpy as np
import sapien
from mani_skill.utils.registration import register_env

from yodo.sim.camera import sapien_pose_matrix
from yodo.sim.tasks.base import YodoTaskEnv, ground_truth, to_sapien_pose
from yodo.sim.tasks.battery_standing import on_its_side
from yodo.sim.tasks.checks import TILT_LIMIT_DEG, axis_angle_deg, box_centre, corners_in
from yodo.sim.tasks.rewards import RewardGoal

MM = 1e-3
MIN_COMPRESSION_M = 2e-3
SPRING_LATERAL_LIMIT_M = 1.0e-3
SPRING_TILT_LIMIT_DEG = 15.0
INSIDE_TOLERANCE_M = 0.5e-3
PLATE_THICKNESS_M = 1e-3
PLATE_MASS_KG = 2e-3
SPRING_TURNS = 6


def lateral_rate(spring: dict) -> float:
    """Lateral rate of a helical compression spring with both ends held (Wahl's formula):
    k_axial / (1.1 (0.204 (L/D)^2 + 0.265)), L its free length and D its mean diameter."""
    mean_d = spring["outer_diameter_m"] - spring["wire_diameter_m"]
    slenderness = spring["free_length_m"] / mean_d
    return spring["rate_n_per_m"] / (1.1 * (0.204 * slenderness**2 + 0.265))


def spring_state(tray_T_plate: np.ndarray, spring: dict) -> dict:
    """Compression along the axis, lateral offset and tilt of the spring's free end (in
    scalars: the gym API reads it at every step)."""
    anchor, axis = spring["anchor_m"], spring["axis"]
    d = [p - a for p, a in zip(np.asarray(tray_T_plate[:3, 3], float).tolist(), anchor)]
    along = sum(x * u for x, u in zip(d, axis))
    return dict(compression_m=spring["free_length_m"] - along,
                lateral_m=math.dist(d, [along * u for u in axis]),
                tilt_deg=axis_angle_deg(tray_T_plate[:3, 0], axis))


def battery_assembly_verdict(tray_T_battery: np.ndarray, battery: dict, tray: dict,
                             spring, points: np.ndarray | None = None) -> tuple[bool, str]:
    """spring: ``spring_state``'s dict, or a callable that gives it (read only for a cell in
    the tray). points: the cell's collision-hull vertices in its own frame. Without them its
    bounding box stands in, which overstates a tilted cell's reach (the box has corners where
    the cylinder and its narrow nub have none)."""
    p = tray["params"]
    half_l, half_w = p["inner_length_mm"] / 2 * MM, p["inner_width_mm"] / 2 * MM
    floor = p["floor_thickness_mm"] * MM
    r = battery["extents_m"][0] / 2
    centre = (tray_T_battery[:3, :3] @ box_centre(battery["bounds_m"])
              + tray_T_battery[:3, 3]).tolist()
    if centre[2] < 0 or max(abs(centre[0]), abs(centre[1])) > max(half_l, half_w) + 0.02:
        return False, "dropped"
    if axis_angle_deg(tray_T_battery[:3, 2], [1, 0, 0], unsigned=True) > TILT_LIMIT_DEG:
        return False, "tilted"
    if points is None:
        c = corners_in(tray_T_battery, battery["bounds_m"])
        slack = r * (np.sqrt(2) - 1) + INSIDE_TOLERANCE_M  # a box corner sticks out sideways
    else:
        c = points @ tray_T_battery[:3, :3].T + tray_T_battery[:3, 3]
        slack = INSIDE_TOLERANCE_M
    inside = (np.abs(c[:, 0]).max() <= half_l + INSIDE_TOLERANCE_M
              and np.abs(c[:, 1]).max() <= half_w + slack
              and c[:, 2].min() >= floor - INSIDE_TOLERANCE_M
              and centre[2] <= floor + r + 2e-3)
    if not inside:
        return False, "outside"
    # The spring is at the tray's -x end and takes the negative end: the cell's axis (negative
    # end to nub) must run towards +x.
    if tray_T_battery[0, 2] < 0:
        return False, "reversed"
    if callable(spring):
        spring = spring()
    if spring["lateral_m"] > SPRING_LATERAL_LIMIT_M or spring["tilt_deg"] > SPRING_TILT_LIMIT_DEG:
        return False, "spring_sideways"
    if spring["compression_m"] < MIN_COMPRESSION_M:
        return False, "spring_not_compressed"
    return True, ""


@register_env("YODO-BatteryAssembly-v1", max_episode_steps=2000)
class BatteryAssemblyEnv(YodoTaskEnv):
    category = "battery"
    task_name = "battery_assembly"

    def select_receptacle(self, instance: dict, options: dict):
        return self.receptacles_for(instance, "battery_tray")[0], None

    def object_start_pose(self, xy, yaw) -> np.ndarray:
        return on_its_side(self.episode.instance, xy, yaw)

    @property
    def spring(self) -> dict:
        return self.episode.receptacle["params"]["spring"]

    def _load_task_extras(self, scene: sapien.Scene) -> None:
        s = self.spring
        half = [PLATE_THICKNESS_M / 2, s["outer_diameter_m"] / 2, s["outer_diameter_m"] / 2]
        body = sapien.physx.PhysxRigidDynamicComponent()
        shape = sapien.physx.PhysxCollisionShapeBox(half_size=half,
                                                    material=sapien.physx.get_default_material())
        # The plate rides inside the tray: only the battery may push it, never the walls.
        shape.set_collision_groups([1, 1, 1 << 28, 0])
        body.attach(shape)
        body.mass = PLATE_MASS_KG
        body.disable_gravity = True
        self.spring_plate = sapien.Entity()
        self.spring_plate.name = "spring_plate"
        self.spring_plate.add_component(body)
        scene.add_entity(self.spring_plate)
        for comp in self.receptacle_actor.components:
            if isinstance(comp, sapien.physx.PhysxRigidStaticComponent):
                for tray_shape in comp.collision_shapes:
                    g = tray_shape.get_collision_groups()
                    tray_shape.set_collision_groups([g[0], g[1], g[2] | 1 << 28, g[3]])
        self._tray_body = self.receptacle_actor.find_component_by_type(
            sapien.physx.PhysxRigidStaticComponent)

    def _initialize_task_extras(self) -> None:
        s = self.spring
        anchor = np.eye(4)
        anchor[:3, 3] = s["anchor_m"]
        tray = self.episode.world_T_receptacle
        rest = anchor.copy()
        rest[0, 3] += s["free_length_m"]
        self.spring_plate.pose = to_sapien_pose(tray @ rest)
        drive = self._scene.create_drive(self._tray_body, to_sapien_pose(anchor),
                                         self.spring_plate, sapien.Pose())
        k = s["rate_n_per_m"]
        k_lat = lateral_rate(s)
        damping = 2 * np.sqrt(k * PLATE_MASS_KG) * 5  # well over critical: no ringing
        drive.set_drive_property_x(k, damping)
        for setter in (drive.set_drive_property_y, drive.set_drive_property_z):
            setter(k_lat, damping)
        # Bending: a torque of k_lat * (L/2)^2 per radian, as for a cantilevered coil.
        k_bend = k_lat * (s["free_length_m"] / 2) ** 2
        for setter in (drive.set_drive_property_twist, drive.set_drive_property_swing):
            setter(k_bend, k_bend * 0.05)
        target = sapien.Pose([s["free_length_m"], 0.0, 0.0])
        drive.set_drive_target(target)
        self._spring_drive = drive
        self._spring_visuals(tray @ anchor)

    def _spring_visuals(self, world_T_anchor: np.ndarray) -> None:
        """The camera sees the spring as a real cell's would: its plate, and its coil as
        ``SPRING_TURNS`` rings spaced evenly between the end wall and the plate (so they close up
        as it compresses). Only the plate is physics."""
        import trimesh

        s = self.spring
        ring = trimesh.creation.annulus(r_min=s["outer_diameter_m"] / 2 - s["wire_diameter_m"],
                                        r_max=s["outer_diameter_m"] / 2,
                                        height=s["wire_diameter_m"])
        ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        plate = trimesh.creation.box([PLATE_THICKNESS_M, s["outer_diameter_m"], s["outer_diameter_m"]])
        self.extra_visuals["spring_plate"] = (plate, lambda: sapien_pose_matrix(self.spring_plate))

        def turn(k: int):
            def world_T():
                T = world_T_anchor.copy()
                T[:3, 3] += (sapien_pose_matrix(self.spring_plate)[:3, 3] - T[:3, 3]) * k / SPRING_TURNS
                return T
            return world_T

        for k in range(1, SPRING_TURNS):
            self.extra_visuals[f"spring_turn{k}"] = (ring, turn(k))

    @ground_truth
    def spring_state(self) -> dict:
        return spring_state(self.in_receptacle_frame(sapien_pose_matrix(self.spring_plate)),
                            self.spring)

    def state_verdict(self) -> tuple[bool, str]:
        return battery_assembly_verdict(self.object_in_receptacle_frame(),
                                        self.episode.instance, self.episode.receptacle,
                                        self.spring_state, self.object_hull_points())

    def reward_goal(self) -> RewardGoal:
        """Lying in the tray on its floor, negative end on the spring at its seated length."""
        tray, s = self.episode.receptacle["params"], self.spring
        r, length = self.episode.instance["extents_m"][0] / 2, self.episode.instance["extents_m"][2]
        x = s["anchor_m"][0] + s["seated_length_m"] + length / 2
        centre = np.array([x, 0.0, tray["floor_thickness_mm"] * MM + r])
        return RewardGoal(centre, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]),
                          symmetric=False)

    def task_state(self) -> dict[str, float]:
        """The spring's compression along its axis and its free end's sideways offset."""
        state = self.spring_state()
        return dict(spring_compression_m=state["compression_m"], spring_lateral_m=state["lateral_m"])
