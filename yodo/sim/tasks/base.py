"""What the three task envs share: the cell, the assets of one episode, seeding and stepping.

An episode is one object instance on the table and its receptacle somewhere in the workspace.
``reset(seed=s, options={...})`` rebuilds the scene (the instance changes between episodes, so
ManiSkill reconfigures every reset). Options, all optional:

- ``instance``: an instance name of the category's manifest (default: a seeded pick among the
  test split, as the trials use held-out objects);
- ``clearance_mm``: gear insertion only, which shaft of the instance (default 0.1);
- ``receptacle_xy``/``receptacle_yaw``, ``object_xy``/``object_yaw``: override the seeded
  placement (hand-placed tests).

While an episode runs (``command`` or ``step``), the env records the first hard push of an arm
link on the table, receptacle or obstacle (``collision``) and when the fingers first opened on
the object (``release_s``); ``verdict()`` reports them as "collision" and, past
``TaskConfig.time_budget_s``, "timeout".

Everything an episode chose is in ``self.episode`` (an ``Episode``). Ground truth (actor poses,
the spring's state) is read through this module and ``yodo.sim``; policies get
``observe()``'s neutral ``Observation`` instead.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import sapien
import torch
import trimesh
from gymnasium.utils import seeding
from scipy.spatial.transform import Rotation
from mani_skill.envs.sapien_env import BaseEnv

from yodo.errors import ArtifactError, YodoError
from yodo.io import read_json
from yodo.observation import Observation
from yodo.perception.cloud import invert
from yodo.planning.motion import pose
from yodo.robot.cell_urdf import ARM_JOINTS, FINGER_LINKS, cell_robot_urdf
from yodo.sim.actors import build_actor, hull_vertices
from yodo.sim.camera import CameraConfig, sapien_pose_matrix
from yodo.sim.cell import (AGENT_UID, HOME_QPOS, CellConfig, YodoIIWAHandE, add_static_box,
                           add_table, cell_physics)
from yodo.sim.tasks import observations, rewards

COLLISION_CHECK_PERIOD_S = 0.1
FAILURE_REASONS = ("dropped", "collision", "stuck_on_top", "tilted", "reversed",
                   "spring_sideways", "spring_not_compressed", "outside", "not_released",
                   "planning_failed", "perception_failed", "keypoint_no_depth", "goal_infeasible", "timeout",
                   "error")


class GroundTruthError(YodoError):
    """A policy read simulator ground truth while its step ran (yodo.boundary, at run time)."""


def ground_truth(accessor):
    """Mark an env accessor as ground truth: it raises inside ``policy_step()``."""
    @functools.wraps(accessor)
    def guarded(self, *args, **kwargs):
        if self._policy_depth:
            raise GroundTruthError(f"a policy step read the env's {accessor.__name__} (ground "
                                   f"truth); policies get observe()'s Observation")
        return accessor(self, *args, **kwargs)
    return guarded


@dataclass
class TaskConfig:
    assets_dir: str = "results/assets"
    # Workspace regions in the robot base frame (x, y bounds in metres).
    object_region_m: tuple[tuple[float, float], tuple[float, float]] = ((0.45, 0.60),
                                                                        (-0.30, -0.15))
    receptacle_region_m: tuple[tuple[float, float], tuple[float, float]] = ((0.45, 0.62),
                                                                            (0.12, 0.28))
    obstacle: bool = False  # a wall between the object's and the receptacle's regions (Fig. 5d)
    obstacle_size_m: tuple[float, float, float] = (0.30, 0.02, 0.20)  # below the home pose
    obstacle_center_xy_m: tuple[float, float] = (0.53, -0.03)
    settle_s: float = 2.0  # the paper's checks run after release and settling
    # Simulated seconds from reset by which the policy must have let go of the object (the
    # oracle needs 13-20 s); an episode that runs past it still holding on is a "timeout".
    time_budget_s: float = 60.0
    # A robot link other than the fingers pressing on the table, receptacle or obstacle harder
    # than this is a "collision" (the fingers touch them by design, gently, while grasping).
    collision_force_n: float = 20.0
    cell: CellConfig = field(default_factory=CellConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)


@dataclass
class Episode:
    seed: int | None
    instance: dict  # manifest entry of the object
    receptacle: dict  # manifest entry of the receptacle
    world_T_receptacle: np.ndarray
    world_T_object0: np.ndarray
    tolerance_mm: float | None


def flag(value: bool) -> torch.Tensor:
    """One env's boolean as ManiSkill's (1,) tensor (from numpy: torch.tensor's parsing of a
    list costs several times as much in a gym step)."""
    return torch.from_numpy(np.array([value]))


def load_manifest(assets_dir: str | Path, category: str) -> tuple[Path, dict]:
    root = Path(assets_dir) / category
    return root, read_json(root / "manifest.json", produced_by="assets")


def yaw_pose(x: float, y: float, z: float, yaw: float, base_rotation=None) -> np.ndarray:
    """A pose at (x, y, z) turned by yaw about z, after base_rotation (if any)."""
    R = Rotation.from_euler("z", yaw).as_matrix()
    return pose(R if base_rotation is None else R @ base_rotation, (x, y, z))


def to_sapien_pose(T: np.ndarray) -> sapien.Pose:
    return sapien.Pose(np.asarray(T, np.float64))


class YodoTaskEnv(BaseEnv):
    """A ManiSkill3 env on the cell; subclasses set ``category`` and implement the task hooks."""

    SUPPORTED_ROBOTS = [AGENT_UID]
    SUPPORTED_OBS_MODES = observations.OBS_MODES
    SUPPORTED_REWARD_MODES = ("sparse", "normalized_dense", "dense", "none")
    # The ray-cast camera renders without a Vulkan device (yodo.sim.tasks.observations).
    metadata = {"render_modes": ["rgb_array", "sensors"], "render_fps": 10}
    category: str = ""
    task_name: str = ""
    # Whether the fingers and the flat supports meet the object through its convex hull
    # (yodo.sim.contact_groups): worth it for objects of many convex parts.
    object_contact_hull: bool = False
    # The grip for this task's parts, N/m per finger (CellConfig.gripper_stiffness overrides it;
    # yodo.sim.cell says why it is per task).
    gripper_stiffness: float = 3000.0

    def __init__(self, *args, task: TaskConfig | None = None, robot_uids=AGENT_UID, **kwargs):
        self.task = task or TaskConfig()
        self.episode: Episode | None = None
        self._root, self._manifest = load_manifest(self.task.assets_dir, self.category)
        self._instances = {e["name"]: e for e in self._manifest["instances"]}
        self._camera = None
        # Called after every command() step with no arguments: recorders (yodo.sim.recording)
        # sample the cell at the camera's rate without the runner knowing of them.
        self.control_listeners: list = []
        # Bodies the camera sees besides the cell, the robot and the object (a demonstrator's
        # hand, yodo.sim.demonstrator): name -> (mesh in its own frame, () -> world_T_mesh).
        # Cleared at every reset; register them before the episode's first observe().
        self.extra_visuals: dict = {}
        self._policy_depth = 0  # > 0 while a policy step runs: ground truth raises
        kwargs.setdefault("obs_mode", "none")
        kwargs.setdefault("reward_mode", "sparse")
        kwargs.setdefault("sim_backend", "physx_cpu")
        kwargs.setdefault("render_backend", "none")
        super().__init__(*args, robot_uids=robot_uids, reconfiguration_freq=1, **kwargs)
        # ManiSkill's step counter seen from numpy (the same memory): step() counts in it
        # without a torch operator, the first of which after the physics costs 0.1-0.3 ms.
        self._elapsed_view = self._elapsed_steps.numpy()

    def reset(self, seed=None, options=None):
        if seed is not None:  # gymnasium's generator, which ManiSkill leaves unset (check_env reads it)
            self._np_random, self._np_random_seed = seeding.np_random(int(np.ravel(seed)[0]))
        return super().reset(seed=seed, options=options)

    # ManiSkill hooks -------------------------------------------------------------------------
    @property
    def _default_sim_config(self):
        return cell_physics(self.task.cell)

    @property
    def _default_sensor_configs(self):
        return []

    @property
    def _default_human_render_camera_configs(self):
        return []

    def _load_agent(self, options: dict):
        # ManiSkill builds the agent from its class alone, so the class carries the cell of the
        # env being loaded (drive gains, gripper, compliance device; set again on every reset).
        cell = self.task.cell
        if cell.gripper_stiffness is None:
            cell = replace(cell, gripper_stiffness=self.gripper_stiffness)
        YodoIIWAHandE.cell = cell
        super()._load_agent(options, sapien.Pose())
        self.agent.cell = cell  # this env's, whatever another env loads next

    def _seeded_rng(self, salt: int) -> np.random.Generator:
        return np.random.default_rng([int(self._episode_seed[0]), salt])

    def _load_scene(self, options: dict):
        options = options or {}
        rng = self._seeded_rng(0)
        instance = self._pick_instance(options.get("instance"), rng)
        receptacle, tolerance = self.select_receptacle(instance, options)
        scene = self.scene.sub_scenes[0]
        self._scene = scene
        self._table = add_table(scene, self.task.cell)
        self.receptacle_actor = build_actor(scene, self._root, receptacle, body_type="static",
                                            name="receptacle")
        self.object_actor = build_actor(scene, self._root, instance, name="object",
                                        contact_hull=self.object_contact_hull)
        self._obstacle = self._add_obstacle(scene) if self.task.obstacle else None
        self.episode = Episode(None, instance, receptacle, np.eye(4), np.eye(4), tolerance)
        self._receptacle_hulls = None
        self._receptacle_frames_cache = None
        self._object_hull = None
        self._reward_goal = None
        self._load_task_extras(scene)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        options = options or {}
        rng = self._seeded_rng(1)
        (rx0, rx1), (ry0, ry1) = self.task.receptacle_region_m
        (ox0, ox1), (oy0, oy1) = self.task.object_region_m
        rxy = options.get("receptacle_xy") or (rng.uniform(rx0, rx1), rng.uniform(ry0, ry1))
        ryaw = options.get("receptacle_yaw", rng.uniform(-np.pi, np.pi))
        oxy = options.get("object_xy") or (rng.uniform(ox0, ox1), rng.uniform(oy0, oy1))
        oyaw = options.get("object_yaw", rng.uniform(-np.pi, np.pi))
        world_T_receptacle = yaw_pose(rxy[0], rxy[1], 0.0, ryaw)
        world_T_object = self.object_start_pose(oxy, oyaw)
        self.receptacle_actor.pose = to_sapien_pose(world_T_receptacle)
        self._receptacle_frames_cache = None
        self.object_actor.pose = to_sapien_pose(world_T_object)
        self.episode.seed = int(self._episode_seed[0])
        self.episode.world_T_receptacle = world_T_receptacle
        self.episode.world_T_object0 = world_T_object
        self.agent.place(HOME_QPOS, self.agent.spec.half_stroke_m)
        self.extra_visuals = {}
        self._initialize_task_extras()
        self._last_command = None
        self._drive_targets = None  # what command() last wrote (step() writes its own)
        self._camera = None  # a new scene: the camera is rebuilt on the next observe()
        self.collision: dict | None = None  # the first hard push of the arm on the cell
        self._control_steps = 0  # since reset, as ManiSkill's elapsed_steps (a tensor)
        self._collision_period = max(1, round(COLLISION_CHECK_PERIOD_S * self.task.cell.control_hz))
        self.release_s: float | None = None  # when the fingers first opened on the object
        self._finger_target = self.agent.gripper.opening_target
        # The base is bolted to the table; the fingers may press on what they grasp near.
        root = self.agent.robot.root.name
        self._arm_bodies = {body: name for name, body in self.agent.bodies().items()
                            if name not in FINGER_LINKS and name != root}
        fixed = [self._table, self.receptacle_actor] + ([self._obstacle] if self._obstacle else [])
        self._cell_bodies = {e.find_component_by_type(sapien.physx.PhysxRigidStaticComponent): e.name
                             for e in fixed}

    def evaluate(self) -> dict:
        return self._evaluation(*self.verdict())

    @staticmethod
    def _evaluation(success: bool, reason: str) -> dict:
        """``evaluate()``'s dict of a verdict (``step`` builds its info from it too)."""
        return dict(success=flag(success), failure_reason=reason)

    # The gym API for policies from outside (yodo.sim.tasks.observations, .rewards) -----------
    def step(self, action):
        """ManiSkill's ``step`` for the one env on the CPU without its torch round trips, which
        cost more than the physics (docs/gym_envs.md): the same controllers, substeps, hooks,
        observation, reward, terminated, truncated and info. A dict action (a change of
        control mode) or ``None`` takes ManiSkill's own."""
        if isinstance(action, torch.Tensor):
            action = action.detach().cpu().numpy()
        if not isinstance(action, (np.ndarray, list, tuple)) or self.gpu_sim_enabled:
            return super().step(action)
        a = np.asarray(action, np.float64)
        if a.shape not in (self._orig_single_action_space.shape, self.action_space.shape):
            raise ValueError(f"action of shape {a.shape}, expected "
                             f"{self._orig_single_action_space.shape}")
        self.agent.set_action(a)
        self._before_control_step()
        for _ in range(self._sim_steps_per_control):
            self.agent.before_simulation_step()
            self._before_simulation_step()
            self.scene.step()
            self._after_simulation_step()
        self._after_control_step()
        self._elapsed_view[0] += 1
        success, reason = self.verdict()  # evaluate()'s, once for the info and the reward
        info = dict(elapsed_steps=self._elapsed_steps, **self._evaluation(success, reason))
        obs = self.get_obs(info)
        self._last_obs = obs
        return obs, self._reward(success), flag(success), flag(False), info

    def get_obs(self, info: dict | None = None, unflattened: bool = False):
        if self._obs_mode in observations.CAMERA_MODES:
            return observations.camera_observation(self, self._obs_mode)
        if self._obs_mode in observations.STATE_MODES:
            return observations.state_observation(self, flat=self._obs_mode == "state"
                                                  and not unflattened)
        return super().get_obs(info, unflattened)

    def _get_obs_extra(self, info: dict) -> dict:
        return observations.to_torch(observations.extra(self, privileged=self._obs_mode
                                                        in observations.STATE_MODES))

    def render_rgb_array(self, camera_name: str | None = None):
        return observations.rgb_image(self)

    def render_sensors(self):
        return observations.rgb_image(self)

    def render_all(self):
        return observations.rgb_image(self)

    def compute_dense_reward(self, obs, action, info: dict):
        return torch.tensor([self._dense_reward(bool(info["success"][0]))])

    def compute_normalized_dense_reward(self, obs, action, info: dict):
        return torch.tensor([self._dense_reward(bool(info["success"][0])) / rewards.MAX_REWARD])

    def _reward(self, success: bool) -> torch.Tensor:
        """``get_reward`` in this env's reward mode from the verdict's success."""
        mode = self._reward_mode
        if mode == "sparse":
            return flag(success)
        r = 0.0 if mode == "none" else self._dense_reward(success)
        return torch.from_numpy(np.array([r / rewards.MAX_REWARD if mode == "normalized_dense" else r],
                                         np.float32))

    def _dense_reward(self, success: bool) -> float:
        if success:
            return rewards.MAX_REWARD
        return rewards.dense_reward(self.reward_terms(), False)

    @ground_truth
    def reward_terms(self) -> dict[str, float]:
        """The dense reward's stages now (yodo.sim.tasks.rewards)."""
        if self._reward_goal is None:
            self._reward_goal = self.reward_goal()
        tcp = self.agent.link_pose("tcp")[:3, 3]
        world_T_object = self.object_pose
        bounds = self.episode.instance["bounds_m"]
        return rewards.stage_terms(
            tcp_m=tcp, world_T_object=world_T_object, world_T_receptacle=self.receptacle_pose,
            bounds_m=bounds, goal=self._reward_goal,
            grasped=rewards.held(tcp, world_T_object, bounds, self.agent.finger_qpos(),
                                 self.agent.gripper.opening_target))

    @ground_truth
    def privileged_state(self) -> dict:
        """The state observation's ground truth: the object's and receptacle's poses
        (sapien.Pose) and the task's parameters."""
        return dict(object=self.object_actor.pose, receptacle=self.receptacle_actor.pose,
                    task=self.task_state())

    def task_state(self) -> dict[str, float]:
        """The task's parameters for the privileged state (the clearance, the spring)."""
        return {}

    # Task hooks: each task defines select_receptacle(instance, options) -> (entry, tolerance_mm),
    # object_start_pose(xy, yaw) -> 4x4, state_verdict() -> (success, failure_reason or "")
    # of the object's pose alone, and reward_goal() -> rewards.RewardGoal.

    @property
    def elapsed_s(self) -> float:
        # The control steps as a Python int: ManiSkill's elapsed_steps counts the same steps
        # in a tensor, which costs more to read than the rest of the success check.
        return self._control_steps / self.task.cell.control_hz

    @ground_truth
    def verdict(self) -> tuple[bool, str]:
        """(success, failure_reason or "") now: no collision so far, the object let go within
        the time budget, the task's check, and the gripper let go."""
        if self.collision is not None:
            return False, "collision"
        budget = self.task.time_budget_s
        if (self.release_s is None and self.elapsed_s > budget) or (self.release_s or 0) > budget:
            return False, "timeout"
        ok, reason = self.state_verdict()
        if ok and self.gripper_touches_object():
            return False, "not_released"
        return ok, reason

    def blame(self, reason: str, detail: str = "") -> tuple[str, str]:
        """(reason, detail) of a run that could not go on: "collision" if an arm link had
        pushed on the cell before (what failed next followed from it), else as given."""
        hit = self.collision
        if hit is None:
            return reason, detail
        return "collision", (f"{hit['link']} pressed on the {hit['body']} with "
                             f"{hit['force_n']:.0f} N at {hit['t_s']:.2f} s, then {detail}")

    def _before_control_step(self, finger_target: float | None = None) -> None:
        """ManiSkill calls this from ``step`` (no finger target: its controller wrote the
        targets, so what ``command`` last wrote is no longer what PhysX holds); ``command``
        passes its own."""
        if finger_target is None:
            self._drive_targets = None
        target = self.agent.gripper.opening_target if finger_target is None else finger_target
        if target > self._finger_target and self.release_s is None and self.gripper_touches_object():
            self.release_s = self.elapsed_s
        self._finger_target = target

    def _after_control_step(self) -> None:
        """Record the first push of an arm link on the fixed cell past ``collision_force_n``.

        Looked for every ``COLLISION_CHECK_PERIOD_S``, in the contacts of the last substep
        PhysX reports: a sustained push shows there, a blow shorter than the period may not.
        Every control step cost as much as stepping the resting cell (a gear on the table is
        some forty contacts to read).
        """
        self._control_steps += 1
        if self.collision is not None or self._control_steps % self._collision_period:
            return
        dt = self.scene.px.timestep
        for contact in self._scene.physx_system.get_contacts():
            a, b = contact.bodies
            link = self._arm_bodies.get(a) or self._arm_bodies.get(b)
            other = self._cell_bodies.get(a) or self._cell_bodies.get(b)
            if link is None or other is None:
                continue
            force = float(np.linalg.norm(sum(p.impulse for p in contact.points))) / dt
            if force > self.task.collision_force_n:
                self.collision = dict(link=link, body=other, force_n=force, t_s=self.elapsed_s)
                return

    def _load_task_extras(self, scene: sapien.Scene) -> None:
        """Extra actors of a task (the spring)."""

    def _initialize_task_extras(self) -> None:
        """Place the extra actors once the receptacle is placed."""

    # Helpers for subclasses and runners ------------------------------------------------------
    def _pick_instance(self, name: str | None, rng) -> dict:
        if name is None:
            names = self.test_instances()
            if not names:
                raise ArtifactError(f"{self.category} manifest has no test instances")
            return self._instances[names[int(rng.integers(len(names)))]]
        if name not in self._instances:
            raise YodoError(f"instance {name!r} is not in the {self.category} manifest "
                            f"({self._root / 'manifest.json'}); known: "
                            f"{', '.join(sorted(self._instances))}")
        return self._instances[name]

    def test_instances(self) -> list[str]:
        """The names of the category's held-out instances, sorted."""
        return sorted(n for n, e in self._instances.items() if e["split"] == "test")

    def receptacles_for(self, instance: dict, kind: str) -> list[dict]:
        return [r for r in self._manifest["receptacles"]
                if r.get("for_instance") == instance["name"] and r["kind"] == kind]

    def _add_obstacle(self, scene: sapien.Scene) -> sapien.Entity:
        (cx, cy), sz = self.task.obstacle_center_xy_m, self.task.obstacle_size_m[2]
        return add_static_box(scene, "obstacle", self.task.obstacle_size_m, (cx, cy, sz / 2))

    @contextlib.contextmanager
    def policy_step(self):
        """While a policy decides (trial runners wrap each of its steps in this), the ground-
        truth accessors (poses, meshes, planning obstacles, the spring, the verdict) raise
        GroundTruthError. The env's own use of them (the camera, its checks, recorders
        listening to its steps) goes on."""
        self._policy_depth += 1
        try:
            yield
        finally:
            self._policy_depth -= 1

    @contextlib.contextmanager
    def _harness(self):
        """The env's own use of ground truth, even inside a policy step."""
        depth, self._policy_depth = self._policy_depth, 0
        try:
            yield
        finally:
            self._policy_depth = depth

    @property
    @ground_truth
    def object_pose(self) -> np.ndarray:
        return sapien_pose_matrix(self.object_actor)

    @property
    @ground_truth
    def receptacle_pose(self) -> np.ndarray:
        return self._receptacle_frames()[0].copy()

    @ground_truth
    def in_receptacle_frame(self, world_T_x: np.ndarray) -> np.ndarray:
        """receptacle_T_x of a world pose."""
        return self._receptacle_frames()[1] @ world_T_x

    @ground_truth
    def object_in_receptacle_frame(self) -> np.ndarray:
        return self.in_receptacle_frame(self.object_pose)

    def _receptacle_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """(world_T_receptacle, its inverse), read once an episode: the receptacle is static,
        and the success check and the reward read it at every gym step."""
        if self._receptacle_frames_cache is None:
            T = sapien_pose_matrix(self.receptacle_actor)
            self._receptacle_frames_cache = (T, invert(T))
        return self._receptacle_frames_cache

    def observe(self) -> Observation:
        """A camera frame of the cell and the robot's joint state (what a policy may see).

        The camera (``TaskConfig.camera``) is mounted at ``CellConfig.world_T_camera``; it is
        built on the first call of an episode and mirrors the robot's links (through its
        kinematics at the measured joints), the object and the receptacle every frame.
        """
        camera = self._posed_camera()
        t = self.elapsed_s
        fingers = self.agent.finger_qpos()
        return Observation(camera.render(t), self.agent.arm_qpos(), float(fingers.sum()), t,
                           np.asarray(fingers, np.float64).copy())

    def background_depth(self, *, robot: bool = False) -> np.ndarray:
        """The cell camera's depth of the static cell: no object, no robot. A real cell composes
        it from captures with the arm in different places (per pixel, the farthest reading);
        the robot's own pixels are the kinematics' to remove (yodo.perception.robot_mask). With
        the arm at home in it, the table the arm hid there reads as foreground once it moves.
        robot: keep the robot where it stands (a human demonstration, where it never moves)."""
        camera = self._posed_camera(away=True, robot_away=not robot)
        depth = camera.render(self.elapsed_s).depth
        self._posed_camera()
        return depth

    def _posed_camera(self, *, away: bool = False, robot_away: bool | None = None):
        """The episode's camera (built on first use) with the robot's links (through its
        kinematics at the measured joints), the object and the extra visuals where they are
        now, or, away, out of every view (under the table); robot_away (default: away) for the
        robot's links."""
        with self._harness():  # what the camera sees is the scene itself
            if self._camera is None:
                self._camera = self._build_camera()
            camera, robot = self._camera
            poses = robot.mesh_poses(self.agent.full_qpos())
            gone = np.eye(4)
            gone[:3, 3] = (0.0, 0.0, -10.0)
            if robot_away is None:
                robot_away = away
            if robot_away:
                poses = [gone] * len(poses)
            for k, T in enumerate(poses):
                camera.set_pose(f"robot/{k}", T)
            camera.set_pose("object", gone if away else self.object_pose)
            for name, (_, world_T) in self.extra_visuals.items():
                camera.set_pose(name, gone if away else world_T())
            return camera

    def _build_camera(self):
        from yodo.robot.kinematics import RobotModel
        from yodo.sim.camera import make_camera

        camera = make_camera(self.task.camera)
        camera.set_camera_pose(self.task.cell.world_T_camera)
        sx, sy, sz = self.task.cell.table_size_m
        camera.add_actor("table", trimesh.creation.box((sx, sy, sz)), static=True)
        camera.set_pose("table", sapien_pose_matrix(self._table))
        rec = self._root / self.episode.receptacle["mesh"]
        camera.add_actor("receptacle", trimesh.load(rec, force="mesh"), static=True)
        camera.set_pose("receptacle", self.receptacle_pose)
        if self._obstacle is not None:
            camera.add_actor("obstacle", trimesh.creation.box(self.task.obstacle_size_m),
                             static=True)
            camera.set_pose("obstacle", sapien_pose_matrix(self._obstacle))
        camera.add_actor("object", self.object_mesh())
        for name, (mesh, _) in self.extra_visuals.items():
            camera.add_actor(name, mesh, albedo=0.5)
        robot = RobotModel(cell_robot_urdf(self.agent.spec), geometry="collision")
        for k, link in enumerate(robot.links):
            camera.add_actor(f"robot/{k}", link.mesh, albedo=0.4)
        return camera, robot

    def gripper_touches_object(self) -> bool:
        fingers = set(self.agent.gripper.fingers)
        body = self.object_actor.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        for contact in self._scene.physx_system.get_contacts():
            bodies = {contact.bodies[0], contact.bodies[1]}
            if body in bodies and bodies & fingers:
                if any(np.linalg.norm(p.impulse) > 1e-6 for p in contact.points):
                    return True
        return False

    @ground_truth
    def planning_obstacles(self) -> list[dict]:
        """Ground-truth collision geometry of the cell (oracle only): table, receptacle, obstacle.

        Each entry: {"name", "kind": "box" | "mesh", "world_T": 4x4, "size" | "mesh"}.
        """
        cell = self.task.cell
        out = [dict(name="table", kind="box", world_T=sapien_pose_matrix(self._table),
                    size=np.array(cell.table_size_m))]
        if self._receptacle_hulls is None:  # an oracle asks several times an episode
            self._receptacle_hulls = trimesh.util.concatenate(
                [trimesh.load(self._root / rel, force="mesh", process=False).convex_hull
                 for rel in self.episode.receptacle["collision"]])
        out.append(dict(name="receptacle", kind="mesh", world_T=self.receptacle_pose,
                        mesh=self._receptacle_hulls))
        if self._obstacle is not None:
            out.append(dict(name="obstacle", kind="box", world_T=sapien_pose_matrix(self._obstacle),
                            size=np.array(self.task.obstacle_size_m)))
        return out

    @ground_truth
    def object_hull_points(self) -> np.ndarray:
        """Vertices of the object's collision hull in its own frame (for exact extents); read
        once an episode (the battery check asks at every gym step)."""
        if self._object_hull is None:
            self._object_hull = hull_vertices(self._root, self.episode.instance)
        return self._object_hull

    @ground_truth
    def object_mesh(self) -> trimesh.Trimesh:
        """The object's render mesh in its own frame (ground truth: oracle and scoring only)."""
        path = self._root / self.episode.instance["mesh"]
        if not path.is_file():
            raise ArtifactError(f"missing mesh {path} (produced by rule 'assets')")
        return trimesh.load(path, force="mesh")

    def command(self, arm_q, opening_half_m: float) -> None:
        """One control step towards arm joint targets and a finger target (pad half-opening).

        The runners' fast path: it writes the same PD targets as the ``pd_joint_pos``
        controller straight to PhysX and steps the physics, skipping ManiSkill's per-step
        controller, observation, reward and success check, which cost several times the
        physics. ``step(action)`` remains the gym API. Runners call ``verdict()`` when needed.

        Only targets that changed are written: writing one wakes the robot, and a cell that
        holds still long enough (PhysX's sleep threshold, for 0.4 s) then sleeps, at a tenth of
        the cost of a step, until a new target or a contact wakes it.
        """
        # Plain Python floats: a control step's bookkeeping costs less than a tenth of its physics.
        q = np.asarray(arm_q, np.float64).reshape(len(ARM_JOINTS))
        opening = float(opening_half_m)
        targets = [*q.tolist(), opening]
        if not all(map(math.isfinite, targets)):
            raise YodoError(f"command: arm targets and opening must be finite, got {q}, {opening_half_m}")
        joints = self.agent.drive_joints
        written = self._drive_targets
        for i, target in enumerate(targets):
            if written is None or target != written[i]:
                if i < len(joints):
                    joints[i].set_drive_target(target)
                else:
                    self.agent.gripper.set_opening_target(opening)
        self._drive_targets = targets
        self._last_command = (q, opening)
        self._before_control_step(opening)
        step = self.scene.px.step
        for _ in range(self._sim_steps_per_control):
            step()
        self._after_control_step()
        self._elapsed_steps += 1
        with self._harness():  # recorders are the harness's, not the policy's
            for listener in self.control_listeners:
                listener()

    def hold(self, seconds: float, opening_half_m: float | None = None) -> None:
        """Keep the current arm targets for a while (settling after release)."""
        q, last_opening = self._last_command or (self.agent.arm_qpos(), None)
        if opening_half_m is None:
            opening_half_m = (last_opening if last_opening is not None
                              else float(self.agent.finger_qpos()[0]))
        for _ in range(max(1, round(seconds * self.task.cell.control_hz))):
            self.command(q, opening_half_m)
