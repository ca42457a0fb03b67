"""A privileged ORACLE policy: it reads simulator ground truth, and exists only to prove that each
simulated task can be solved and that its success check is right. It is never a method of the
paper's tables (those get camera images only; see yodo.boundary).

Per episode it (1) makes a task-compatible top-down grasp from the object's true pose, (2)
plans with RRT* to a keypose 5 cm from the receptacle, carrying the object, (3) re-measures how
the object sits in the hand, then (4) steers the TCP with damped least squares (the Jacobian)
along the task's insertion waypoints, expressed as object poses in the receptacle frame, (5)
releases, retreats, and lets the scene settle before the env's check gives the verdict.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from yodo.planning.rrt import PlannerConfig, plan, time_parameterize
from yodo.robot.cell_urdf import GripperSpec
from yodo.robot.collision import CollisionChecker, Obstacle
from yodo.robot.kinematics import ArmModel, IKConfig
from yodo.sim.tasks.checks import box_corners

MM = 1e-3


@dataclass
class OracleConfig:
    keypose_distance_m: float = 0.05  # the paper's keypose, 5 cm from the receptacle
    pregrasp_height_m: float = 0.06
    lift_height_m: float = 0.08
    speed_m_s: float = 0.06  # Cartesian speed in free space near objects
    insert_speed_m_s: float = 0.01  # through contact
    grasp_close_s: float = 0.6
    release_s: float = 0.4
    planner_budget_s: float = 3.0
    seed: int = 0


class PolicyFailure(Exception):
    """A trial-ending failure with one of the env's failure reasons."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def _rot(axis: str, angle: float) -> np.ndarray:
    return Rotation.from_euler(axis, angle).as_matrix()


def pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # TCP z pointing down, fingers closing along world y
STANDING_TILT = np.radians(45.0)


class Oracle:
    def __init__(self, env, cfg: OracleConfig | None = None):
        self.env = env
        self.cfg = cfg or OracleConfig()
        self.spec = GripperSpec()
        self.arm = ArmModel(self.spec)
        self.stats = dict(plan_s=[], plans=0)
        self._q_cmd = None
        self._opening = self.spec.half_stroke_m

    # --- low-level motion ---------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return 1.0 / self.env.task.cell.control_hz

    def _send(self, q, opening=None) -> None:
        if opening is not None:
            self._opening = opening
        self._q_cmd = np.asarray(q, np.float64)
        self.env.command(self._q_cmd, self._opening)

    def _checker(self, attached=None) -> CollisionChecker:
        obstacles = []
        for o in self.env.planning_obstacles():
            if o["kind"] == "box":
                obstacles.append(Obstacle.box(o["name"], o["size"], o["world_T"]))
            else:
                obstacles.append(Obstacle.convex(o["name"], o["mesh"], o["world_T"]))
        checker = CollisionChecker(self.arm, obstacles, margin_m=0.005)
        if attached is not None:
            checker.attach(*attached)
        return checker

    def _ik(self, world_T_tcp, q_seed, *, checker=None, restarts=0):
        cfg = IKConfig(restarts=restarts, max_iterations=60)
        if checker is None:
            return self.arm.ik(world_T_tcp, q_seed=q_seed, seed=self.cfg.seed, config=cfg)
        return checker.ik_collision_free(world_T_tcp, q_seed=q_seed, seed=self.cfg.seed,
                                         config=cfg)

    def move_free(self, world_T_tcp, checker: CollisionChecker) -> None:
        """RRT* in joint space to an IK solution of the target, then follow it in time."""
        goal = self._ik(world_T_tcp, self._q_cmd, checker=checker, restarts=30)
        if not goal.success:
            raise PolicyFailure("planning_failed", "no collision-free IK for the keypose")
        result = plan(checker, self._q_cmd, goal.q,
                      PlannerConfig(time_budget_s=self.cfg.planner_budget_s, seed=self.cfg.seed))
        self.stats["plans"] += 1
        self.stats["plan_s"].append(result.plan_s)
        if not result.success:
            raise PolicyFailure("planning_failed", result.reason)
        traj = time_parameterize(result.path, self.arm.velocity_limits * 0.5,
                                 self.arm.acceleration_limits * 0.5, self.dt)
        for q in traj.q[1:]:
            self._send(q)

    def move_line(self, world_T_tcp, speed: float) -> None:
        """Straight-line Cartesian motion of the TCP, each step solved by damped least squares."""
        start = self.arm.fk(self._q_cmd)
        dist = np.linalg.norm(world_T_tcp[:3, 3] - start[:3, 3])
        ang = Rotation.from_matrix(start[:3, :3].T @ world_T_tcp[:3, :3]).magnitude()
        steps = max(1, int(np.ceil(max(dist / speed, ang / 0.5) / self.dt)))
        slerp = Slerp([0, 1], Rotation.from_matrix([start[:3, :3], world_T_tcp[:3, :3]]))
        q = self._q_cmd
        for k in range(1, steps + 1):
            s = k / steps
            target = pose(slerp(s).as_matrix(), (1 - s) * start[:3, 3] + s * world_T_tcp[:3, 3])
            res = self._ik(target, q)
            if not res.success:
                raise PolicyFailure("planning_failed", "Cartesian step left the workspace")
            q = res.q
            self._send(q)

    def align(self, world_T_obj_goal: np.ndarray, *, tolerance_m: float = 1e-5,
              iterations: int = 6) -> None:
        """Servo the TCP until the object's true pose reaches the goal (before contact).

        With X the unknown hand-to-object transform, including the compliance device's
        deflection: object = FK(q) X, so the TCP that puts the object at the goal is
        goal inv(object) FK(q).
        """
        for _ in range(iterations):
            self.env.hold(0.1, self._opening)
            obj = self.env.object_pose
            if np.linalg.norm(obj[:3, 3] - world_T_obj_goal[:3, 3]) < tolerance_m:
                return
            tcp = world_T_obj_goal @ np.linalg.inv(obj) @ self.arm.fk(self._q_cmd)
            res = self._ik(tcp, self._q_cmd)
            if not res.success:
                raise PolicyFailure("planning_failed", "alignment step left the workspace")
            self._send(res.q)

    def gripper(self, opening: float, seconds: float) -> None:
        for _ in range(max(1, round(seconds / self.dt))):
            self._send(self._q_cmd, opening)

    # --- the episode --------------------------------------------------------------------------
    def run(self) -> dict:
        env = self.env
        t0, sim0 = time.perf_counter(), env.elapsed_steps.item() * self.dt
        self._q_cmd = env.agent.arm_qpos()
        reason = ""
        try:
            self._solve()
            env.hold(env.task.settle_s)
            ok, reason = env.verdict()
        except PolicyFailure as failure:
            ok, reason = False, failure.reason
        sim_s = env.elapsed_steps.item() * self.dt - sim0
        return dict(success=bool(ok), failure_reason=reason, sim_s=sim_s,
                    wall_s=time.perf_counter() - t0, plan_s=list(self.stats["plan_s"]))

    def _solve(self) -> None:
        env, cfg = self.env, self.cfg
        checker = self._checker()
        for grasp in self.grasp_poses(env.object_pose):
            pre = grasp.copy()
            pre[2, 3] += cfg.pregrasp_height_m
            # The grasp itself touches the table's safety margin: only the pregrasp is checked.
            if (self._ik(pre, self._q_cmd, checker=checker, restarts=10).success
                    and self._ik(grasp, self._q_cmd, restarts=10).success):
                break
        else:
            raise PolicyFailure("planning_failed", "no reachable grasp")
        self.move_free(pre, checker)
        self.move_line(grasp, cfg.speed_m_s)
        self.gripper(0.0, cfg.grasp_close_s)
        lift = self.arm.fk(self._q_cmd)
        lift[2, 3] += cfg.lift_height_m
        self.move_line(lift, cfg.speed_m_s)

        tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        world_T_rec = env.receptacle_pose
        checker = self._checker(attached=(env.object_mesh(), tcp_T_obj))
        waypoints = None
        # The goal is symmetric (yaw about the axis, and for a standing battery either end
        # down): take the first goal orientation whose keypose has a collision-free IK.
        for R in self.goal_rotations():
            candidate = self.insertion_waypoints(R)  # receptacle_T_object; [0] is the keypose
            key_tcp = world_T_rec @ candidate[0] @ np.linalg.inv(tcp_T_obj)
            if self._ik(key_tcp, self._q_cmd, checker=checker, restarts=10).success:
                waypoints = candidate
                break
        if waypoints is None:
            raise PolicyFailure("planning_failed", "no reachable goal orientation")
        self.move_free(key_tcp, checker)
        env.hold(0.3, self._opening)
        # Re-measure the object in the hand, as the trajectory is of the object, not the TCP.
        tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        approach, *through = waypoints[1:]
        self.move_line(world_T_rec @ approach @ np.linalg.inv(tcp_T_obj), cfg.speed_m_s)
        self.align(world_T_rec @ approach)
        tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        for wp in through:
            self.move_line(world_T_rec @ wp @ np.linalg.inv(tcp_T_obj), cfg.insert_speed_m_s)
        self.gripper(self.spec.half_stroke_m, cfg.release_s)
        up = self.arm.fk(self._q_cmd)
        up[2, 3] += cfg.keypose_distance_m
        self.move_line(up, cfg.speed_m_s)

    # --- task knowledge -----------------------------------------------------------------------
    def grasp_poses(self, world_T_obj: np.ndarray) -> list[np.ndarray]:
        """Candidate world_T_tcp grasps: fingers across the object's middle (a gear's rim, a
        battery's diameter), the TCP as low as the fingertips allow.

        To stand a battery up, the hand must end with the cell's axis vertical. From a top-down
        grasp that means a horizontal gripper, whose wrist then hits the table; so the standing
        task grasps with the gripper tilted by ``STANDING_TILT`` about its closing axis (the
        pads stay on the cell's sides) and ends tilted the other way.
        """
        inst = self.env.episode.instance
        centre = world_T_obj[:3, :3] @ np.mean(inst["bounds_m"], axis=0) + world_T_obj[:3, 3]
        if self.env.category == "gear":
            yaw = 0.0
        else:
            axis = world_T_obj[:3, 2]
            yaw = float(np.arctan2(axis[1], axis[0]))  # fingers close across the cell's axis
        tilts = [STANDING_TILT, -STANDING_TILT] if self.env.task_name == "battery_standing" else [0.0]
        out = []
        for tilt in tilts:
            # Lowest fingertip corner above the table by 1.5 mm.
            reach = (self.spec.pad_height_m / 2 * np.cos(tilt)
                     + self.spec.finger_size_m[0] / 2 * abs(np.sin(tilt)))
            R = _rot("z", yaw) @ TOOL_DOWN @ _rot("y", tilt)
            out.append(pose(R, [centre[0], centre[1], max(centre[2], reach + 1.5 * MM)]))
        return out

    def goal_rotations(self) -> list[np.ndarray]:
        """Final object orientations in the receptacle frame, nearest the carried one first."""
        env = self.env
        rec_T_obj = np.linalg.inv(env.receptacle_pose) @ env.object_pose
        x = rec_T_obj[:3, 0]
        yaw = float(np.arctan2(x[1], x[0]))
        # The object is symmetric about its axis: any yaw is a goal; try the carried one first.
        ups = [_rot("z", yaw + d) for d in np.radians([0, 45, -45, 90, -90, 135, -135, 180])]
        if env.task_name == "battery_standing":  # either end down
            return [R for up in ups for R in (up, up @ _rot("x", np.pi))]
        return ups

    def insertion_waypoints(self, R: np.ndarray) -> list[np.ndarray]:
        """Object poses in the receptacle frame: keypose, approach, then through contact."""
        env, d = self.env, self.cfg.keypose_distance_m
        ep = env.episode
        # Height of the object's origin above its lowest point in orientation R.
        rise = -(box_corners(ep.instance["bounds_m"]) @ R.T)[:, 2].min()
        if env.task_name == "gear_insertion":
            p = ep.receptacle["params"]
            top = (p["base_height_mm"] + p["shaft_length_mm"]) * MM
            levels = [top + d, top + 2 * MM, p["base_height_mm"] * MM + 1 * MM]
        elif env.task_name == "battery_standing":
            top = ep.receptacle["params"]["height_mm"] * MM
            levels = [top + d, top + 10 * MM, top + 0.5 * MM]
        else:
            raise PolicyFailure("planning_failed", f"the oracle has no plan for {env.task_name}")
        return [pose(R, [0.0, 0.0, z + rise]) for z in levels]
