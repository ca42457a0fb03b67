"""Joint-space planning (OMPL AORRTC and RRT*) around an obstacle, and the path's timing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from yodo.errors import YodoError
from yodo.planning.rrt import PlannerConfig, path_states, plan
from yodo.planning.trajectory import time_parameterize
from yodo.robot.collision import CollisionChecker, Obstacle
from yodo.robot.kinematics import ArmModel


def _at(x, y, z) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _down(x, y, z) -> np.ndarray:
    T = np.diag([1.0, -1.0, -1.0, 1.0])  # TCP z pointing at the table
    T[:3, 3] = (x, y, z)
    return T


READY = np.array([0.0, 0.7, 0.0, -1.6, 0.0, 0.85, 0.0])


@pytest.fixture(scope="module")
def scene():
    """Arm, table and a 0.25 m wall between a start and a goal on either side of it."""
    arm = ArmModel(world_T_base=_at(-0.55, 0.0, 0.0))
    table = Obstacle.box("table", (1.2, 0.8, 0.05), _at(0.0, 0.0, -0.025))
    wall = Obstacle.box("wall", (0.4, 0.04, 0.25), _at(0.1, 0.0, 0.125))
    checker = CollisionChecker(arm, [table, wall], margin_m=0.01)
    start = checker.ik_collision_free(_down(0.1, -0.2, 0.25), q_seed=READY)
    goal = checker.ik_collision_free(_down(0.1, 0.2, 0.25), q_seed=READY)
    assert start.success and goal.success
    return checker, start.q, goal.q


def test_path_avoids_the_wall(scene):
    checker, q_start, q_goal = scene
    # The straight joint-space line sweeps the gripper through the wall.
    assert any(checker.in_collision(q) for q in path_states(np.stack([q_start, q_goal]), 0.02))
    for algorithm in ("rrtstar", "aorrtc"):
        config = PlannerConfig(algorithm=algorithm, seed=1)
        r = plan(checker, q_start, q_goal, config)
        assert r.success and r.reason == "", (algorithm, r.reason)
        assert np.array_equal(r.path[0], q_start) and np.array_equal(r.path[-1], q_goal)
        states = path_states(r.path, config.resolution_rad)
        assert not any(checker.in_collision(q) for q in states), algorithm
        lo, hi = checker.arm.joint_limits
        assert np.all(r.path >= lo) and np.all(r.path <= hi)
        assert r.cost_rad == pytest.approx(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum())
        assert r.iterations > 0 and r.plan_s < config.time_budget_s + 0.5


def test_seeded_planning_is_deterministic(scene):
    checker, q_start, q_goal = scene
    a = plan(checker, q_start, q_goal, PlannerConfig(seed=4))
    b = plan(checker, q_start, q_goal, PlannerConfig(seed=4))
    assert a.success and np.array_equal(a.path, b.path) and a.iterations == b.iterations


def test_a_free_straight_line_needs_no_search(scene):
    checker, q_start, _ = scene
    nearby = q_start + 0.05
    r = plan(checker, q_start, nearby)
    assert r.success and r.iterations == 0 and len(r.path) == 2


def test_failures_are_reasons_not_exceptions(scene):
    checker, q_start, q_goal = scene
    through_table = np.array([0.0, 2.0, 0.0, -0.3, 0.0, 0.3, 0.0])
    assert plan(checker, through_table, q_goal).reason == "start_in_collision"
    assert plan(checker, q_start, through_table).reason == "goal_in_collision"
    beyond = q_goal.copy()
    beyond[0] = 3.1
    assert plan(checker, q_start, beyond).reason == "goal_out_of_limits"
    # A budget spent before the search's first iteration (the start and goal checks alone
    # outlast a nanosecond): the planner gives up, it does not hang.
    for algorithm in ("aorrtc", "rrtstar"):
        r = plan(checker, q_start, q_goal, PlannerConfig(algorithm=algorithm, time_budget_s=1e-9))
        assert not r.success and r.reason == "no_path_within_budget", algorithm
        assert r.plan_s < 0.5 and r.path.shape == (0, 7) and r.cost_rad == np.inf
    with pytest.raises(YodoError):
        plan(checker, q_start[:6], q_goal)
    with pytest.raises(YodoError):
        PlannerConfig(algorithm="prm")


def test_time_parameterisation_respects_the_limits(scene):
    checker, q_start, q_goal = scene
    path = plan(checker, q_start, q_goal, PlannerConfig(seed=2)).path
    arm = checker.arm
    vmax, amax = arm.velocity_limits, arm.acceleration_limits
    dt = 0.01
    traj = time_parameterize(path, control_period_s=dt, velocity_limits=vmax,
                             acceleration_limits=amax)
    assert np.allclose(np.diff(traj.t), dt) and traj.t[0] == 0.0
    assert np.array_equal(traj.q[0], path[0]) and np.allclose(traj.q[-1], path[-1])
    assert np.all(np.abs(traj.qd) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(traj.qdd) <= amax * (1 + 1e-9))
    # Finite differences of the samples agree with the reported velocities (within one step's
    # worth of acceleration) and stay under the limits.
    fd = np.diff(traj.q, axis=0) / dt
    assert np.all(np.abs(fd) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(fd - 0.5 * (traj.qd[1:] + traj.qd[:-1])) <= amax * dt)
    # Every waypoint is a sample, reached at rest, and the motion never leaves the segments.
    for w in path:
        k = np.argmin(np.linalg.norm(traj.q - w, axis=1))
        assert np.allclose(traj.q[k], w) and np.allclose(traj.qd[k], 0.0)
    # What the planner checked (states at its resolution) keeps the margin; the samples between
    # them may dip into the margin by less than a resolution step's motion, but touch nothing.
    assert not any(checker.in_collision(q) for q in path_states(path, PlannerConfig().resolution_rad))
    touching = CollisionChecker(arm, checker.obstacles, margin_m=0.0)
    assert not any(touching.in_collision(q) for q in traj.q)


def test_time_parameterisation_edge_cases():
    one = time_parameterize(np.zeros((1, 7)), control_period_s=0.01, velocity_limits=1.0,
                            acceleration_limits=1.0)
    assert one.duration_s == 0.0 and one.q.shape == (1, 7)
    # A 1 rad move of one joint with v = 1, a = 1 is a triangle profile: 2 s.
    move = time_parameterize(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]), control_period_s=0.01,
                             velocity_limits=(1.0, 1.0), acceleration_limits=(1.0, 1.0))
    assert move.duration_s == pytest.approx(2.0)
    assert np.abs(move.qd[:, 0]).max() == pytest.approx(1.0, abs=0.01)
    with pytest.raises(YodoError):
        time_parameterize(np.zeros((2, 7)), control_period_s=0.0, velocity_limits=1.0,
                          acceleration_limits=1.0)
    with pytest.raises(YodoError):
        time_parameterize(np.zeros((2, 7)), control_period_s=0.01, velocity_limits=-1.0,
                          acceleration_limits=1.0)


def test_a_held_object_is_carried_over_the_wall(scene):
    checker, q_start, q_goal = scene
    arm = checker.arm
    holding = CollisionChecker(arm, checker.obstacles, margin_m=checker.margin_m)
    rod = trimesh.creation.cylinder(radius=0.015, height=0.15)
    holding.attach(rod, _at(0.0, 0.0, 0.075))  # 15 cm sticking out of the fingers
    assert not holding.in_collision(q_start) and not holding.in_collision(q_goal)
    r = plan(holding, q_start, q_goal, PlannerConfig(seed=0))
    assert r.success, r.reason
    states = path_states(r.path, PlannerConfig().resolution_rad)
    assert not any(holding.in_collision(q) for q in states)
    # Where the TCP crosses the wall's plane, the rod's tip (15 cm out along TCP z) is above it.
    tips = [arm.fk(q) @ np.array([0.0, 0.0, 0.15, 1.0]) for q in states
            if abs(arm.fk(q)[1, 3]) < 0.02]
    assert tips and min(tip[2] for tip in tips) > 0.25
