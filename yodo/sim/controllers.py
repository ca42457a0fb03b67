"""The cell agent's gym-API controllers, as ManiSkill's agents define theirs.

``pd_joint_pos`` (absolute arm targets, as ``YodoTaskEnv.command`` writes them),
``pd_joint_delta_pos`` (each arm joint by up to 0.1 rad a step) and ``pd_ee_delta_pose`` (the
TCP by up to 0.1 m and 0.1 rad a step, ManiSkill's PD EE pose controller with the TCP as its
end effector), each with the gripper: one opening for both fingers. The delta controllers' arm
actions and every gripper action are normalised to [-1, 1] (ManiSkill's ``normalize_action``);
gripper -1 is closed, +1 fully open.

The EE controller reads the TCP from the flange, the arm articulation's last link (the hand is
an articulation of its own on the compliance device, ``yodo.sim.gripper``), as the flange's
fixed offset with the device at rest, the TCP of the project's kinematics: a deflected device
moves the real TCP off the commanded one by the deflection, as on the real cell.

The joint controllers and the gripper take the action as numpy and write the PhysX joints
directly (``YodoIIWAHandE.set_action``): ManiSkill's batched torch path cost 1.3 ms a control
step, twice the physics of the cell (docs/gym_envs.md).
"""

from __future__ import annotations

import numpy as np
import sapien
import torch
from gymnasium import spaces
from mani_skill.agents.controllers import (PDEEPoseControllerConfig, PDJointPosControllerConfig)
from mani_skill.agents.controllers.base_controller import BaseController, ControllerConfig
from mani_skill.agents.controllers.pd_ee_pose import PDEEPoseController
from mani_skill.agents.controllers.pd_joint_pos import PDJointPosController
from mani_skill.utils import gym_utils
from mani_skill.utils.structs import Pose

from yodo.robot.cell_urdf import ARM_JOINTS, FLANGE_LINK, GripperSpec
from yodo.robot.kinematics import IKConfig, shared_arm_model

CONTROL_MODES = ("pd_joint_pos", "pd_joint_delta_pos", "pd_ee_delta_pose")
JOINT_DELTA_RAD = 0.1
EE_DELTA_M = 0.1
EE_DELTA_RAD = 0.1
EE_IK_ITERATIONS = 20  # a step of at most 0.1 m and 0.1 rad converges in a few


def write_targets(physx_joints, q) -> None:
    for joint, target in zip(physx_joints, q.tolist() if isinstance(q, np.ndarray) else q):
        joint.set_drive_target(float(target))


def attach_physx(controller) -> None:
    """The PhysX joints and articulation under a ManiSkill controller's (single-env) structs."""
    controller._physx_joints = [j._objs[0] for j in controller.joints]
    controller._physx_articulation = controller.articulation._objs[0]
    controller._qpos_index = controller.active_joint_indices.cpu().numpy()
    controller._qpos_list = controller._qpos_index.tolist()


class CellJointPosController(PDJointPosController):
    """ManiSkill's PD joint-position controller (absolute or delta) for the one env on the CPU:
    the same targets, computed in numpy and written to the PhysX joints as
    ``YodoTaskEnv.command`` writes them."""

    def _initialize_joints(self):
        super()._initialize_joints()
        attach_physx(self)

    def _initialize_action_space(self):
        super()._initialize_action_space()
        space = self.single_action_space
        low, high = space.low.astype(np.float64), space.high.astype(np.float64)
        # ManiSkill's scaling, 0.5 (high + low) + 0.5 (high - low) clip(a), in the same order
        self._mid, self._half = (0.5 * (high + low)).tolist(), (0.5 * (high - low)).tolist()

    def set_action(self, action):
        """In Python floats: seven numbers, and numpy's calls cost more than the arithmetic
        when the physics has just run."""
        a = np.asarray(action, np.float64).reshape(-1).tolist()
        if len(a) != len(self._mid):
            raise ValueError(f"arm action of {len(a)} numbers, expected {len(self._mid)}")
        if self._normalize_action:
            a = [m + h * min(1.0, max(-1.0, x)) for m, h, x in zip(self._mid, self._half, a)]
        if self.config.use_delta:
            q = self._physx_articulation.get_qpos().tolist()
            a = [q[i] + x for i, x in zip(self._qpos_list, a)]
        write_targets(self._physx_joints, a)
        self.target_q = np.array(a)

    # set_action takes the env's action as numpy (YodoIIWAHandE.set_action): ManiSkill's
    # torch slicing and conversions cost as much as the targets.
    takes_numpy = True


class CellJointPosControllerConfig(PDJointPosControllerConfig):
    controller_cls = CellJointPosController


class GripperOpeningController(BaseController):
    """Writes the opening to the fingers' drives (``yodo.sim.gripper``): they are joints of the
    hand's own articulation, and ManiSkill's joint controllers drive only the agent's one."""

    sets_target_qpos = False
    sets_target_qvel = False

    def _initialize_joints(self):
        self.joints = []
        self.active_joint_indices = torch.zeros(0, dtype=torch.long)

    def _initialize_action_space(self):
        self.single_action_space = spaces.Box(0.0, self.config.upper, shape=(1,),
                                              dtype=np.float32)

    def set_drive_property(self):
        """The fingers' drives are set where they are built."""

    takes_numpy = True

    def set_action(self, action):
        a = min(1.0, max(-1.0, float(np.asarray(action, np.float64).reshape(-1)[0])))
        self.config.gripper.set_opening_target(0.5 * (a + 1.0) * self.config.upper)


class GripperOpeningControllerConfig(ControllerConfig):
    """The gym API's gripper command: one half-opening (0 to ``upper`` m) for both fingers'
    drives, normalised to [-1, 1]."""

    controller_cls = GripperOpeningController
    normalize_action = True

    def __init__(self, gripper, upper: float):
        super().__init__(joint_names=[])
        self.gripper, self.upper = gripper, upper


class PDTcpDeltaPoseController(PDEEPoseController):
    """ManiSkill's PD EE delta-pose controller about the TCP: ManiSkill's action scaling and
    target pose, the TCP's, solved by the project's damped least squares (``ArmModel.ik`` on
    the TCP frame, seeded at the measured joints, the best joints where it does not converge).
    ManiSkill's CPU IK ran 100 pinocchio iterations a step: 38 steps/s."""

    def _initialize_joints(self):
        super()._initialize_joints()
        attach_physx(self)
        self._arm = shared_arm_model(self.config.spec)
        q = self._arm.neutral
        T = np.linalg.inv(self._arm.fk(q, FLANGE_LINK)) @ self._arm.fk(q)  # the TCP on the flange
        self._flange_T_tcp = Pose.create(sapien.Pose(T), device=self.device)
        self._ik = IKConfig(restarts=0, max_iterations=EE_IK_ITERATIONS)
        self.target_q = None

    @property
    def ee_pose(self):
        return self.ee_link.pose * self._flange_T_tcp

    def _clip_and_scale_action(self, action):
        """Translation as ManiSkill scales it; rotation clipped by its norm and scaled by
        ``rot_upper`` (ManiSkill's scales it by ``rot_lower``, which turns it the other way)."""
        pos = gym_utils.clip_and_scale_action(action[:, :3], self.action_space_low[:3],
                                              self.action_space_high[:3])
        rot = action[:, 3:]
        rot = rot / torch.clamp(torch.linalg.norm(rot, dim=1, keepdim=True), min=1.0)
        return torch.hstack([pos, rot * self.config.rot_upper])

    def set_action(self, action):
        action = self._preprocess_action(action)
        target = self.compute_target_pose(self.ee_pose_at_base, action)
        world_T_tcp = target.to_transformation_matrix()[0].cpu().numpy().astype(np.float64)
        q = self._physx_articulation.get_qpos()[self._qpos_index].astype(np.float64)
        self.target_q = self._arm.ik(world_T_tcp, q_seed=q, config=self._ik).q
        write_targets(self._physx_joints, self.target_q)


class PDTcpDeltaPoseControllerConfig(PDEEPoseControllerConfig):
    controller_cls = PDTcpDeltaPoseController

    def __init__(self, spec: GripperSpec, urdf_path: str, stiffness, damping, force_limit):
        super().__init__(list(ARM_JOINTS), pos_lower=-EE_DELTA_M, pos_upper=EE_DELTA_M,
                         rot_lower=-EE_DELTA_RAD, rot_upper=EE_DELTA_RAD, stiffness=stiffness,
                         damping=damping, force_limit=force_limit, ee_link=FLANGE_LINK,
                         urdf_path=urdf_path)
        self.spec = spec


def cell_controllers(agent) -> dict:
    """The agent's controller configs by name (ManiSkill's ``_controller_configs``)."""
    c, spec = agent.cell, agent.spec
    drive = (c.arm_stiffness, c.arm_damping, c.arm_force_limit)
    gripper = GripperOpeningControllerConfig(agent.gripper, spec.half_stroke_m)
    arm = CellJointPosControllerConfig(list(ARM_JOINTS), None, None, *drive, normalize_action=False)
    delta = CellJointPosControllerConfig(list(ARM_JOINTS), -JOINT_DELTA_RAD, JOINT_DELTA_RAD, *drive,
                                         use_delta=True)
    ee = PDTcpDeltaPoseControllerConfig(spec, agent.urdf_path, *drive)
    arms = dict(pd_joint_pos=arm, pd_joint_delta_pos=delta, pd_ee_delta_pose=ee)
    return {mode: dict(arm=arms[mode], gripper=gripper) for mode in CONTROL_MODES}
