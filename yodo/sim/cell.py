"""The paper's robot cell (Sec. V-A) in SAPIEN, as a ManiSkill3 agent plus its fixed furniture.

- The agent ``yodo_iiwa_hande`` is the robot of ``yodo.robot.cell_urdf``: LBR iiwa 14, passive
  compliance device, Hand-E-like gripper. PhysX gets it in two articulations, the arm to the
  flange and the hand, joined by the device as one D6 joint (``yodo.sim.gripper`` says why and
  how); its readings are the URDF's 13 joints. Like the real arm in position mode, every arm
  joint is a stiff PD drive on a joint-position target, and gravity is off on the robot's links
  (the KUKA controller compensates its own weight; the payload's weight still loads the drives).
- The compliance device is not commanded: spring-damper drives hold it at rest, so contact
  forces deflect the gripper as the paper's device does.
- The fingers follow one opening command (``yodo.sim.controllers`` for the gym API, the same
  drive targets as ``YodoTaskEnv.command``). Each finger is a soft spring to its
  target, not a force-saturated drive: commanded closed, a finger squeezes with
  ``gripper_stiffness`` x its opening, and the two forces only balance when the object sits
  midway between the fingers. That centring is what the real gripper's rack-and-pinion coupling
  does; with saturated forces the grasped object drifts sideways between the fingers. It is
  not exact: where other constraints hold a drive still, PhysX's implicit drives lose static
  force in proportion to their damping, so at ``gripper_damping`` 60 N s/m the fingers end some
  0.9 N apart on a gear and hold it 0.5 mm off centre (0.03 N at 1 N s/m). The oracle servos
  the object's true pose, so the offset does not matter to it.
- The grip is set per task, as the real gripper's force is per application: 1000 N/m for the
  gears (21 N on a 42 mm gear), 3000 N/m for the cells (16 N on an AAA cell, 51 N on a D cell).
  One setting cannot serve both. A light part squeezed hard between two articulation links is
  a stiff mass ratio for the solver: a 6 mm, 11 g gear crept 2-3 mm and tilted in a 63 N grip
  over one transfer, and 6 of 12 of its transfers across the wall failed (none at 21 N). An AAA
  cell pushing the tray's spring needs its 16 N: at 5 N every assembly failed.
- The table top is the plane z = 0 of the world, which is also the robot's base frame.
- The camera is statically mounted; ``world_T_camera`` is its calibration to the robot base.

Physics settings (``cell_physics``): PhysX CPU, TGS with 20/2 iterations, rest offset 0,
contact offset 1 mm, friction 0.5 and SAT contacts, as in ``yodo.sim.physics`` (see there for
why), but a 4 ms step. At 4 ms a gear still slides over its 0.1 mm shaft (inserted at 40 um a
step, below the fit's 50 um radial gap), and the cell runs about four times faster than at
1 ms. What else was measured, with the oracle on the single 16-link articulation of before the
split below (20 seeded episodes for each of the five settings unless noted, with the per-task
grip below; "for x %" is the stepping time saved):

- larger steps: 5 ms lost 3 of 100 (a gear stuck on top, an arm on the table, a cell out of
  reach) for 15 %. At the same iterations per simulated second: 5 ms / 25 lost 1 for 3 %,
  6.7 ms / 33 lost 2 (a cell outside the tray, a plan) for 10-20 %, 10 ms / 50 lost 8 (gears stuck on
  top at 0.1 mm, cells outside) for 30 %;
- fewer iterations: 16 lost 1 for 7 %; 12 kept every gear but lost 3 of 20 assemblies for
  7 %, and for the gears alone saves 22 % but fails 4 of 12 transfers of the thinnest gear
  across the wall (none at 20); one velocity iteration dropped a gear for nothing measurable;
  a free arm at 4 iterations instead of 8 lost none, for less than the noise;
- the PGS solver at 20/2 passed 57 of 100 (dropped and stuck gears, starts in collision) and
  was slower.

Where a step's time went (perf, a gear held in the air, the robot one 16-link articulation):
half was PhysX's Featherstone solve of the articulation (its joints, the propagation of the
pads' impulses, and TGS's integration at every iteration, each per link and iteration), at the
held object's 20 iterations; the gear's 140 shapes' bounds and broad phase took 8 %, the
contacts 5 %, Python 1 %. Inserting adds the bore's contacts on the shaft; making the shaft a
capsule under a polygon cap did not help, as the cap meets every bore part for most of the
slide and the capsule adds pairs of its own. The cost follows the link count, not the joints'
degrees of freedom: awake at 20 iterations in a bare scene, the 8-link arm alone steps in
70-75 us, the 16-link robot in 145-200 us whether its compliance and finger joints move or are
fixed. Hence the split into an 8-link arm and a 3-link hand (``yodo.sim.gripper``): holding a
gear in the air now costs 1.0 ms a control step instead of 1.2 (a hand of three rigid bodies on
D6 joints took 0.74, but held parts off centre). ``YodoTaskEnv.command``'s bookkeeping is 16 us
of a control step, 53 us of physics when the cell sleeps.

Contact roles (``yodo.sim.contact_groups``): the fingers and the flat supports (the table, a
shaft's base) meet a gear through its convex hull, the shaft meets its exact bore. Holding a
gear then costs half as much per step (a pad's face on a hull, not on dozens of teeth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sapien
import torch
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.registration import register_agent
from mani_skill.utils.structs.types import DefaultMaterialsConfig, SceneConfig, SimConfig

from yodo.robot.cell_urdf import ARM_JOINTS, FLANGE_LINK, GripperSpec, cell_robot_urdf
from yodo.sim import contact_groups
from yodo.sim.camera import look_at
from yodo.sim.controllers import cell_controllers
from yodo.sim.gripper import Gripper
from yodo.sim.physics import PhysicsConfig

AGENT_UID = "yodo_iiwa_hande"
# Arm folded over the table, TCP pointing down about 0.35 m above it.
HOME_QPOS = np.array([0.0, 0.35, 0.0, -1.75, 0.0, 1.05, 0.0])


@dataclass
class CellConfig:
    physics: PhysicsConfig = field(default_factory=lambda: PhysicsConfig(
        timestep_s=4e-3, solver_position_iterations=20, solver_velocity_iterations=2))
    control_hz: int = 50
    arm_stiffness: float = 1e5  # N m / rad: a position-controlled KUKA barely yields
    arm_damping: float = 500.0  # near critical; more lags the targets (targets carry no velocity)
    arm_force_limit: float = 300.0
    arm_solver_position_iterations: int = 8
    # N / m; None: the task's setting (``YodoTaskEnv.gripper_stiffness``), as an integrator sets a
    # gripper's force for the parts of an application.
    gripper_stiffness: float | None = None
    gripper_damping: float = 60.0
    gripper_force_limit_n: float = 200.0
    # Passive compliance device: lateral N/m and tilt N m/rad springs with their dampers.
    compliance_lateral_stiffness: float = 3000.0
    compliance_lateral_damping: float = 30.0
    compliance_tilt_stiffness: float = 300.0
    compliance_tilt_damping: float = 3.0
    pad_friction: float = 1.0
    table_size_m: tuple[float, float, float] = (1.4, 1.2, 0.05)
    table_center_xy_m: tuple[float, float] = (0.45, 0.0)
    camera_eye_m: tuple[float, float, float] = (1.05, 0.0, 0.75)
    camera_target_m: tuple[float, float, float] = (0.55, 0.0, 0.0)

    @property
    def world_T_camera(self) -> np.ndarray:
        return look_at(self.camera_eye_m, self.camera_target_m)


def cell_physics(cfg: CellConfig) -> SimConfig:
    """ManiSkill's sim config from the one PhysicsConfig."""
    p = cfg.physics
    sim_hz = round(1.0 / p.timestep_s)
    if sim_hz % cfg.control_hz:
        raise ValueError(f"control_hz {cfg.control_hz} must divide the physics rate {sim_hz} Hz")
    return SimConfig(
        sim_freq=sim_hz, control_freq=cfg.control_hz,
        scene_config=SceneConfig(
            gravity=np.array(p.gravity), bounce_threshold=2.0, contact_offset=p.contact_offset_m,
            rest_offset=p.rest_offset_m, solver_position_iterations=p.solver_position_iterations,
            solver_velocity_iterations=p.solver_velocity_iterations, enable_pcm=p.enable_pcm,
            enable_tgs=True),
        default_materials_config=DefaultMaterialsConfig(
            static_friction=p.static_friction, dynamic_friction=p.dynamic_friction,
            restitution=p.restitution))


@register_agent(override=True)
class YodoIIWAHandE(BaseAgent):
    uid = AGENT_UID
    urdf_path = None  # generated at load time: the arm, by yodo.robot.cell_urdf
    urdf_config = None
    disable_self_collisions = True  # the arm's hulls overlap at its joints
    cell = CellConfig()
    spec = GripperSpec()
    keyframes = dict(home=Keyframe(pose=sapien.Pose(), qpos=HOME_QPOS))

    def _load_articulation(self, initial_pose=None):
        self.urdf_path = cell_robot_urdf(self.spec, part="arm")
        super()._load_articulation(initial_pose)

    def _after_loading_articulation(self):
        c = self.cell
        for link in self.robot.links:
            for obj in link._objs:
                obj.disable_gravity = True
        # PhysX solves an island at the most iterations any of its bodies asks for: the arm
        # alone in free motion gets by with fewer, and still gets 20 when holding an object.
        self.robot._objs[0].set_solver_position_iterations(c.arm_solver_position_iterations)
        self.gripper = Gripper(self.scene.sub_scenes[0], self.robot.links_map[FLANGE_LINK]._objs[0],
                               self.spec, c)
        # PhysX joints of the arm (one env): the runners' fast command path.
        physx_joints = self.robot._objs[0].get_active_joints()
        names = [j.name for j in self.robot.active_joints]  # same order, without scene prefixes
        self.drive_joints = [physx_joints[names.index(n)] for n in ARM_JOINTS]

    @property
    def _controller_configs(self):
        if self.cell.gripper_stiffness is None:
            raise ValueError("CellConfig.gripper_stiffness is unset: the task env sets it "
                             "(YodoTaskEnv.gripper_stiffness) before it loads the agent")
        return cell_controllers(self)

    def set_action(self, action):
        """ManiSkill's, for the one env on the CPU: the action checked and made numpy once,
        each controller its slice (``yodo.sim.controllers``)."""
        a = np.asarray(action, np.float64).reshape(-1)
        if not all(map(math.isfinite, a.tolist())):  # a numpy reduction costs more, cold
            raise ValueError(f"action must be finite, got {a}")
        combined = self.controller
        for uid, controller in combined.controllers.items():
            start, end = combined.action_mapping[uid]
            part = a[start:end]
            if not getattr(controller, "takes_numpy", False):
                part = torch.as_tensor(part[None], dtype=torch.float32)
            controller.set_action(part)

    def place(self, arm_q, opening_half_m: float) -> None:
        """Set the arm's joints and put the gripper on the flange at rest (a reset)."""
        q = torch.as_tensor(np.asarray(arm_q, np.float32)[None])
        self.robot.set_qpos(q)
        self.robot.set_qvel(torch.zeros_like(q))
        self.gripper.place(opening_half_m)

    # Plain-numpy views of the (single-env) state, for planners and success checks.
    # The PhysX articulation's own arrays: ManiSkill's batched tensors cost more than the read.
    def arm_qpos(self) -> np.ndarray:
        return np.asarray(self.robot._objs[0].get_qpos()[:len(ARM_JOINTS)], np.float64)

    def arm_qvel(self) -> np.ndarray:
        return np.asarray(self.robot._objs[0].get_qvel()[:len(ARM_JOINTS)], np.float64)

    def finger_qpos(self) -> np.ndarray:
        return self.gripper.finger_qpos()

    def compliance_qpos(self) -> np.ndarray:
        return self.gripper.compliance_qpos()

    def full_qpos(self) -> np.ndarray:
        """The URDF's 13 joints (arm, device, fingers), as ``RobotModel`` takes them."""
        return np.concatenate([self.arm_qpos(), self.compliance_qpos(), self.finger_qpos()])

    def get_proprioception(self):
        """The gym API's state observation (ManiSkill's default reads the agent's articulation
        alone, the arm): ``qpos``, the URDF's 13 joints; ``qvel``, the rates of the arm's and the
        fingers' 9. The device's rates are left out: PhysX's velocity of the hand's root does
        not follow its motion on the D6 joint (TGS corrects the joint's pose without it), and
        the real device is passive, without sensors."""
        return {k: torch.from_numpy(np.asarray(v, np.float32)[None])
                for k, v in self.proprioception().items()}

    def proprioception(self) -> dict[str, np.ndarray]:
        """``get_proprioception`` as numpy, unbatched."""
        return dict(qpos=self.full_qpos(),
                    qvel=np.concatenate([self.arm_qvel(), self.gripper.finger_qvel()]))

    def link_pose(self, name: str) -> np.ndarray:
        """World pose (4x4) of a URDF link or frame: an arm link, or one of the gripper's."""
        T = self.gripper.frame_pose(name)
        if T is not None:
            return T
        if name not in self.robot.links_map:
            raise KeyError(f"no link {name!r} on the cell's robot")
        return self.robot.links_map[name].pose.to_transformation_matrix()[0].cpu().numpy()

    def bodies(self) -> dict:
        """Every PhysX body of the robot, by its URDF link name."""
        links = {link.name: link._objs[0] for link in self.robot.links}
        return {**links, **self.gripper.bodies}


def add_static_box(scene: sapien.Scene, name: str, size, centre) -> sapien.Entity:
    """A static box collider of full extents ``size`` centred at ``centre`` (world frame)."""
    sx, sy, sz = size
    component = sapien.physx.PhysxRigidStaticComponent()
    component.attach(sapien.physx.PhysxCollisionShapeBox(
        half_size=[sx / 2, sy / 2, sz / 2], material=sapien.physx.get_default_material()))
    entity = sapien.Entity()
    entity.name = name
    entity.add_component(component)
    entity.pose = sapien.Pose(list(map(float, centre)))
    scene.add_entity(entity)
    return entity


def add_table(scene: sapien.Scene, cfg: CellConfig) -> sapien.Entity:
    """The table: its top face is the world plane z = 0."""
    sz = cfg.table_size_m[2]
    table = add_static_box(scene, "table", cfg.table_size_m,
                           (cfg.table_center_xy_m[0], cfg.table_center_xy_m[1], -sz / 2))
    contact_groups.assign(
        table.find_component_by_type(sapien.physx.PhysxRigidStaticComponent).collision_shapes,
        "support")
    return table
