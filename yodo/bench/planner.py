"""`yodo bench planner`: joint-space plan time and success around a wall, and its parts' cost.

Scene: the cell's arm with its base 0.55 m behind the workspace centre, a 1.2 x 0.8 m table
(top at z = 0) and a wall on it, 0.25 m high, 0.4 m long and 4 cm thick, across the
workspace. Each query draws a start TCP pose on one side of the wall and a goal on the other
(gripper pointing down, random yaw, 8-30 cm above the table), turns both into collision-free
IK solutions seeded at a ready pose, and plans between them with the seeded planner
(``algorithm=aorrtc``, the default, or ``algorithm=rrtstar``). Every returned path is re-checked
state by state at the planner's resolution, and at a quarter of it without the margin (what
execution would touch between the checked states).

Args are key=value strings: queries=N (default 20), seed=N, margin_m=X (collision margin,
default 0.01), control_period_s=X (for the trajectory duration, default 0.01), checks=N (random
configurations for collision_check_us, default 2000), and any PlannerConfig field except seed
(time_budget_s=2, resolution_rad=0.02, ...).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from yodo.bench.options import parse
from yodo.planning.motion import pose
from yodo.planning.rrt import PlannerConfig, path_states, plan
from yodo.planning.trajectory import time_parameterize
from yodo.robot.collision import CollisionChecker, Obstacle
from yodo.robot.kinematics import ArmModel

ROBOT_BASE = (-0.55, 0.0, 0.0)
TABLE_EXTENTS = (1.2, 0.8, 0.05)
WALL_EXTENTS = (0.4, 0.04, 0.25)  # x (along the workspace), y (thickness), z (height)
WALL_CENTRE = (0.1, 0.0, 0.125)
# Where start (y < 0) and goal (y > 0) TCP poses are drawn: metres, world frame.
TCP_X, TCP_ABS_Y, TCP_Z = (-0.05, 0.25), (0.12, 0.3), (0.08, 0.3)
READY = np.array([0.0, 0.7, 0.0, -1.6, 0.0, 0.85, 0.0])  # elbow up, gripper down, over the table


def _parse(args: list[str]) -> tuple[dict, PlannerConfig]:
    planner_defaults = {f.name: getattr(PlannerConfig(), f.name)
                        for f in dataclasses.fields(PlannerConfig) if f.name != "seed"}
    opts, planner = parse(args, {"queries": 20, "seed": 0, "margin_m": 0.01,
                                 "control_period_s": 0.01, "checks": 2000},
                          {"queries": 1, "seed": 0, "margin_m": 0.0, "checks": 1},
                          planner_defaults)
    return opts, PlannerConfig(**planner)


def scene(margin_m: float = 0.01) -> CollisionChecker:
    """The bench's arm, table and wall."""
    arm = ArmModel(world_T_base=pose(np.eye(3), ROBOT_BASE))
    table = Obstacle.box("table", TABLE_EXTENTS, pose(np.eye(3), (0.0, 0.0, -TABLE_EXTENTS[2] / 2)))
    wall = Obstacle.box("wall", WALL_EXTENTS, pose(np.eye(3), WALL_CENTRE))
    return CollisionChecker(arm, [table, wall], margin_m=margin_m)


def _tcp_pose(rng: np.random.Generator, side: float) -> np.ndarray:
    yaw = rng.uniform(-np.pi, np.pi)
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # z down, yaw about it
    T[:3, 3] = (rng.uniform(*TCP_X), side * rng.uniform(*TCP_ABS_Y), rng.uniform(*TCP_Z))
    return T


def _free_configuration(checker, rng, side, ik_times, attempts: int = 10):
    """A collision-free IK solution of a random TCP pose on one side of the wall."""
    for _ in range(attempts):
        t0 = time.perf_counter()
        r = checker.ik_collision_free(_tcp_pose(rng, side), q_seed=READY,
                                      seed=int(rng.integers(2**31)))
        ik_times.append(time.perf_counter() - t0)
        if r.success:
            return r.q
    return None


def run(args: list[str]) -> dict:
    opts, base_config = _parse(list(args))
    checker = scene(opts["margin_m"])
    arm = checker.arm
    # What execution would touch: no margin, four times the planner's resolution.
    contact = CollisionChecker(arm, checker.obstacles, margin_m=0.0)

    rng = np.random.default_rng(opts["seed"])
    lo, hi = arm.joint_limits
    samples = rng.uniform(lo, hi, (opts["checks"], arm.nq))
    t0 = time.perf_counter()
    free = sum(not checker.in_collision(q) for q in samples)
    check_us = 1e6 * (time.perf_counter() - t0) / len(samples)

    plan_s, costs, ratios, durations, ik_times = [], [], [], [], []
    failures: dict[str, int] = {}
    unchecked = invalid_paths = touching_paths = 0
    for k in range(opts["queries"]):
        query_rng = np.random.default_rng([opts["seed"], k])
        q_start = _free_configuration(checker, query_rng, -1.0, ik_times)
        q_goal = _free_configuration(checker, query_rng, 1.0, ik_times)
        if q_start is None or q_goal is None:
            unchecked += 1
            continue
        result = plan(checker, q_start, q_goal,
                      dataclasses.replace(base_config, seed=opts["seed"] * 1000 + k))
        plan_s.append(result.plan_s)
        if not result.success:
            failures[result.reason] = failures.get(result.reason, 0) + 1
            continue
        costs.append(result.cost_rad)
        ratios.append(result.cost_rad / np.linalg.norm(q_goal - q_start))
        states = path_states(result.path, base_config.resolution_rad)
        invalid_paths += any(checker.in_collision(q) for q in states)
        fine = path_states(result.path, base_config.resolution_rad / 4)
        touching_paths += any(contact.in_collision(q) for q in fine)
        durations.append(time_parameterize(
            result.path, control_period_s=opts["control_period_s"],
            velocity_limits=arm.velocity_limits,
            acceleration_limits=arm.acceleration_limits).duration_s)

    planned = len(plan_s)
    t_plan = np.asarray(plan_s) if plan_s else np.full(1, np.nan)
    return {
        "planner": f"ompl {base_config.algorithm}",
        "queries": opts["queries"],
        "queries_without_ik": unchecked,  # no collision-free IK for a drawn pose: not planned
        "success_rate": round(len(costs) / planned, 4) if planned else 0.0,
        "failures": failures,
        "paths_in_collision": invalid_paths,  # re-checked at the planner's resolution: must be 0
        "paths_touching_between_checks": touching_paths,  # margin 0, resolution / 4
        "rrt_plan_s_median": round(float(np.median(t_plan)), 4),
        "rrt_plan_s_p90": round(float(np.percentile(t_plan, 90)), 4),
        "rrt_plan_s_max": round(float(np.max(t_plan)), 4),
        "time_budget_s": base_config.time_budget_s,
        "path_cost_rad_median": round(float(np.median(costs)), 3) if costs else None,
        "cost_over_straight_median": round(float(np.median(ratios)), 3) if ratios else None,
        "trajectory_s_median": round(float(np.median(durations)), 3) if durations else None,
        "collision_check_us": round(check_us, 1),
        "random_configurations_free": round(free / len(samples), 3),
        "ik_ms_median": round(1e3 * float(np.median(ik_times)), 3) if ik_times else None,
        "ik_calls": len(ik_times),
    }
