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

import functools
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from yodo.planning.motion import ArmMotion, MotionFailure, pose, rot
from yodo.policy.grasp import grasp_poses
from yodo.robot.cell_urdf import GripperSpec
from yodo.robot.collision import CollisionChecker, obstacles_from
from yodo.robot.kinematics import IKConfig, shared_arm_model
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
    # The position-controlled arm trails a moving target by ~0.75 mm at the insertion speed; let
    # it arrive before letting go, or a cell meant to drop 0.5 mm onto its platform drops 1.25.
    arrive_s: float = 0.2
    planner_budget_s: float = 3.0
    seed: int = 0


LIMIT_ROOM_RAD = 0.15
KEY_RESTARTS = 6


class Oracle:
    def __init__(self, env, cfg: OracleConfig | None = None, command=None):
        """command(q, opening_half_m): one control step (default ``env.command``; the gym API's
        ``step`` through ``yodo.sim.tasks.evaluation``)."""
        self.env = env
        self.cfg = cfg or OracleConfig()
        self.spec = GripperSpec()
        self.arm = shared_arm_model(self.spec)
        self.motion = ArmMotion(self.arm, command or env.command, 1.0 / env.task.cell.control_hz,
                                q=env.agent.arm_qpos(), opening=self.spec.half_stroke_m,
                                seed=self.cfg.seed, planner_budget_s=self.cfg.planner_budget_s)
        self._key_q = None  # the keypose's joints, once a goal is chosen
        # Where the episode is, for recorders that score per phase (yodo.sim.recording):
        # approach, grasp (closing and lifting), transport, last_inch (from the keypose on).
        self.phase = "approach"

    @property
    def _q_cmd(self) -> np.ndarray:
        return self.motion.q

    def _checker(self, attached=None) -> CollisionChecker:
        checker = CollisionChecker(self.arm, obstacles_from(self.env.planning_obstacles()),
                                   margin_m=0.005)
        if attached is not None:
            checker.attach(*attached)
        return checker

    def align(self, world_T_obj_goal: np.ndarray, *, tolerance_m: float = 1e-5,
              iterations: int = 6) -> None:
        """Servo the TCP until the object's true pose reaches the goal (before contact).

        With X the unknown hand-to-object transform, including the compliance device's
        deflection: object = FK(q) X, so the TCP that puts the object at the goal is
        goal inv(object) FK(q).
        """
        for _ in range(iterations):
            self.motion.hold(0.1)
            obj = self.env.object_pose
            if np.linalg.norm(obj[:3, 3] - world_T_obj_goal[:3, 3]) < tolerance_m:
                return
            tcp = world_T_obj_goal @ np.linalg.inv(obj) @ self.arm.fk(self._q_cmd)
            res = self.motion.ik(tcp, self._q_cmd)
            if not res.success:  # a joint limit in the way: go on from here, the check decides
                return
            self.motion.send(res.q)

    def run(self) -> dict:
        env = self.env
        t0, sim0 = time.perf_counter(), env.elapsed_steps.item() * self.motion.control_period_s
        detail = ""
        try:
            self._solve()
            self.motion.hold(env.task.settle_s)
            ok, reason = env.verdict()
        except MotionFailure as failure:
            ok = False
            reason, detail = env.blame(failure.reason, str(failure))
        sim_s = env.elapsed_steps.item() * self.motion.control_period_s - sim0
        return dict(success=bool(ok), failure_reason=reason, failure_detail=detail, sim_s=sim_s,
                    wall_s=time.perf_counter() - t0, plan_s=list(self.motion.plan_s))

    def _goal(self, tcp_T_obj: np.ndarray, checker: CollisionChecker, *,
              limit_room_rad: float = LIMIT_ROOM_RAD):
        """(waypoints, keypose TCP, its joints) of the first goal orientation whose keypose and
        insertion path are reachable.

        The goal is symmetric (yaw about the object's axis):
        candidates are tried nearest the hand's current orientation first.
        """
        world_T_rec = self.env.receptacle_pose
        now = self.arm.fk(self._q_cmd)[:3, :3]
        options = []
        for R in self.goal_rotations(tcp_T_obj):
            waypoints = self.insertion_waypoints(R, tcp_T_obj)  # receptacle_T_object
            key_tcp = world_T_rec @ waypoints[0] @ np.linalg.inv(tcp_T_obj)
            turn = Rotation.from_matrix(now.T @ key_tcp[:3, :3]).magnitude()
            options.append((turn, waypoints, key_tcp))

        # Several arm configurations per goal: IK from the current joints first, then from
        # the keypose found before the grasp, then seeded random restarts (IK branches differ
        # in how the rest of the way goes).
        for _, waypoints, key_tcp in sorted(options, key=lambda o: o[0]):
            for attempt in range(2 + KEY_RESTARTS):
                if attempt == 0:
                    key = self.motion.ik(key_tcp, self._q_cmd, checker=checker, restarts=10)
                elif attempt == 1 and self._key_q is None:
                    continue
                else:
                    seed_q = self._key_q if attempt == 1 else None
                    key = self.arm.ik(key_tcp, q_seed=seed_q, seed=self.cfg.seed + attempt,
                                      config=IKConfig(restarts=0 if seed_q is not None else 1,
                                                      max_iterations=150),
                                      accept=lambda q: not checker.in_collision(q))
                # The hand is re-measured later: leave room to correct.
                if (key.success and self.arm.within_limits(key.q, limit_room_rad)
                        and self._path_clear(key.q, waypoints, tcp_T_obj, limit_room_rad)):
                    self._key_q = key.q
                    return waypoints, key_tcp, key.q
        return None

    def _lifted(self, q) -> np.ndarray:
        lift = self.arm.fk(q)
        lift[2, 3] += self.cfg.lift_height_m
        return lift

    def _liftable(self, q) -> bool:
        """Whether the lift from a grasp at joints q gets there: a tilted grasp can leave a
        wrist joint at its limit, and the straight lift then has nowhere to go."""
        return self.motion.line_reachable(q, self._lifted(q), self.cfg.speed_m_s)

    @functools.cached_property
    def _surroundings(self) -> CollisionChecker:
        """The table and any obstacle: all that the arm must clear while the object is in
        contact with the receptacle."""
        around = [o for o in self._checker().obstacles if o.name != "receptacle"]
        return CollisionChecker(self.arm, around, margin_m=0.002)

    def _path_clear(self, q, waypoints, tcp_T_obj, limit_room_rad: float) -> bool:
        """Whether the insertion waypoints past the keypose are reachable from joints q, one by
        one, with ``limit_room_rad`` to spare at every joint limit.

        Past the keypose the object touches the receptacle by design, so the way is only
        checked against the table and the obstacle (the wrist and forearm must stay clear of
        them; a platform beside the wall once had the forearm come down on it).
        """
        world_T_rec, around = self.env.receptacle_pose, self._surroundings
        for wp in waypoints[1:]:
            step = self.motion.ik(world_T_rec @ wp @ np.linalg.inv(tcp_T_obj), q)
            if (not step.success or not self.arm.within_limits(step.q, limit_room_rad)
                    or around.in_collision(step.q)):
                return False
            q = step.q
        return True

    def _solve(self) -> None:
        env, cfg = self.env, self.cfg
        checker = self._checker()
        # The fingers reach into the table's safety margin at the grasp: the descent to it is
        # checked against everything else (a wall beside the object catches the elbow).
        beside = CollisionChecker(self.arm, [o for o in checker.obstacles if o.name != "table"],
                                  margin_m=checker.margin_m)
        mesh = env.object_mesh().convex_hull  # all the checker keeps of it
        inst = env.episode.instance
        tray = env.episode.receptacle["params"] if env.task_name == "battery_assembly" else None
        for grasp in grasp_poses(env.task_name, env.object_pose, inst["bounds_m"], self.spec,
                                 tray=tray):
            pre = grasp.copy()
            pre[2, 3] += cfg.pregrasp_height_m
            expected = np.linalg.inv(grasp) @ env.object_pose
            pre_q = self.motion.ik(pre, self._q_cmd, checker=checker, restarts=10)
            # Where the straight descent from those joints ends (move_line tracks it from there).
            down = self.motion.ik(grasp, pre_q.q) if pre_q.success else pre_q
            if (down.success and not beside.in_collision(down.q)
                    and self._liftable(down.q)
                    and self._goal(expected, self._checker(attached=(mesh, expected)))):
                break
        else:
            raise MotionFailure("planning_failed", "no grasp with a reachable goal")
        self.motion.move_free(pre, checker, pre_q.q)
        self.motion.move_line(grasp, cfg.speed_m_s)
        self.phase = "grasp"
        self.motion.gripper(0.0, cfg.grasp_close_s)
        self.motion.move_line(self._lifted(self._q_cmd), cfg.speed_m_s)

        tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        world_T_rec = env.receptacle_pose
        checker = self._checker(attached=(mesh, tcp_T_obj))
        # The grasp chose a goal with room to spare; the hand's real hold may use some of it.
        goal = self._goal(tcp_T_obj, checker, limit_room_rad=LIMIT_ROOM_RAD / 3)
        if goal is None:
            raise MotionFailure("planning_failed", "no reachable goal orientation")
        # The keypose's joint solution is the one the rest of the way was checked from.
        waypoints, key_tcp, key_q = goal
        self.phase = "transport"
        self.motion.move_free(key_tcp, checker, key_q)
        self.phase = "last_inch"
        self.motion.hold(0.3)
        # Re-measure the object in the hand, as the trajectory is of the object, not the TCP.
        tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        if env.task_name == "battery_assembly":  # the cell may have turned in the grip
            waypoints = self.insertion_waypoints(self.goal_rotations(tcp_T_obj)[0], tcp_T_obj)
        if not self._path_clear(self._q_cmd, waypoints, tcp_T_obj, 0.0):
            # The hold moved during the transfer and the way in now runs into a joint limit:
            # choose again with the hold as it is, and go there from here.
            checker = self._checker(attached=(mesh, tcp_T_obj))
            goal = self._goal(tcp_T_obj, checker, limit_room_rad=LIMIT_ROOM_RAD / 3)
            if goal is None:
                raise MotionFailure("planning_failed", "no reachable goal orientation for the "
                                    "hold measured at the keypose")
            waypoints, key_tcp, key_q = goal
            self.motion.move_free(key_tcp, checker, key_q)
            self.motion.hold(0.3)
            tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        # Servo out the last error where it matters: before a tight fit (gear, platform), and
        # for the tray at the end of the push, where the spring deflects the compliance device.
        servo_at = 2 if env.task_name == "battery_assembly" else 1
        for k, wp in enumerate(waypoints[1:], start=1):
            speed = cfg.speed_m_s if k == 1 else cfg.insert_speed_m_s
            self.motion.move_line(world_T_rec @ wp @ np.linalg.inv(tcp_T_obj), speed)
            if k == servo_at:
                self.align(world_T_rec @ wp, tolerance_m=1e-4 if servo_at == 2 else 1e-5)
                tcp_T_obj = np.linalg.inv(self.arm.fk(self._q_cmd)) @ env.object_pose
        self.motion.hold(cfg.arrive_s)
        self.motion.gripper(self.spec.half_stroke_m, cfg.release_s)
        up = self.arm.fk(self._q_cmd)
        up[2, 3] += cfg.keypose_distance_m
        self.motion.move_line(up, cfg.speed_m_s)

    def goal_rotations(self, tcp_T_obj: np.ndarray) -> list[np.ndarray]:
        """Final object orientations in the receptacle frame (its symmetric copies), for the
        object held in the hand as tcp_T_obj."""
        env = self.env
        yaws = np.radians(np.arange(0, 360, 45))
        # The object is symmetric about its own axis: any rotation about it is a goal.
        if env.task_name == "battery_assembly":  # lying along the tray, flat end at the spring
            lying = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
            # Of those, the one that keeps the hand upright: the fingers straddle the side
            # walls, and a hand rolled about the cell (a cell that turned in the grip) dips a
            # fingertip onto a rim as the cell is levelled in.
            tcp_z = tcp_T_obj[:3, :3].T[:, 2]  # in the object's frame
            return [lying @ rot("z", -np.arctan2(tcp_z[1], tcp_z[0]))]
        # Upright: a gear either face down (it is flip-symmetric where it matters), a cell on its
        # negative end (the standing check fails one on its nub: "reversed").
        return [rot("z", a) for a in yaws]

    def insertion_waypoints(self, R: np.ndarray, tcp_T_obj: np.ndarray,
                            min_tilt_deg: float = 0.0) -> list[np.ndarray]:
        """Object poses in the receptacle frame: keypose, approach, then through contact.

        ``min_tilt_deg``: battery assembly's tilt on the way in is at least this (the oracle's
        own is just enough for its cell's far end to clear the far wall).
        """
        env, d = self.env, self.cfg.keypose_distance_m
        ep = env.episode
        if env.task_name == "battery_assembly":
            return self._assembly_waypoints(R, tcp_T_obj, np.radians(min_tilt_deg))
        # Height of the object's origin above its lowest point in orientation R.
        rise = -(box_corners(ep.instance["bounds_m"]) @ R.T)[:, 2].min()
        if env.task_name == "gear_insertion":
            p = ep.receptacle["params"]
            top = (p["base_height_mm"] + p["shaft_length_mm"]) * MM
            levels = [top + d, top + 2 * MM, p["base_height_mm"] * MM + 1 * MM]
        else:
            top = ep.receptacle["params"]["height_mm"] * MM
            levels = [top + d, top + 10 * MM, top + 0.5 * MM]
        return [pose(R, [0.0, 0.0, z + rise]) for z in levels]

    def _assembly_waypoints(self, R: np.ndarray, tcp_T_obj: np.ndarray,
                            min_tilt: float = 0.0) -> list[np.ndarray]:
        """Flat end first, tilted just enough for the far end to clear the far wall (or by
        ``min_tilt``, radians, where that is more): down in
        front of the spring, push it 3 mm past its seated length, level the cell about its
        flat end (the far end drops inside the tray), then let go; the spring seats it.

        The object's origin is the centre of the flat (negative) end; its z axis runs to the nub.
        """
        ep, d = self.env.episode, self.cfg.keypose_distance_m
        tray, spring = ep.receptacle["params"], ep.receptacle["params"]["spring"]
        r, length = ep.instance["extents_m"][0] / 2, ep.instance["extents_m"][2]
        floor = tray["floor_thickness_mm"] * MM
        anchor_x = spring["anchor_m"][0]

        def at(theta: float, x_flat: float, lift: float = 0.0) -> np.ndarray:
            Rt = rot("y", -theta) @ R  # the nub end up by theta
            return pose(Rt, [x_flat, 0.0, floor + r * np.cos(theta) + 0.5 * MM + lift])

        rim_above_axis = tray["wall_height_mm"] * MM - r
        tilt = np.arcsin(min(1.0, (r + rim_above_axis + 2 * MM) / length)) + np.radians(2)
        tilt = max(tilt, min_tilt)
        # The tilted flat end's upper rim reaches r sin(tilt) back towards the spring.
        x_out = anchor_x + spring["free_length_m"] + r * np.sin(tilt) + 2 * MM
        # 3 mm past the seated length: the compliance device gives way about 1 mm to the spring.
        x_in = anchor_x + spring["seated_length_m"] - 3.0 * MM
        return [at(tilt, x_out, d), at(tilt, x_out), at(tilt, x_in), at(tilt / 2, x_in),
                at(0.0, x_in)]

