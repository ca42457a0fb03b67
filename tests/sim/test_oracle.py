"""The privileged oracle solves the tasks it is meant to prove solvable, and fails cleanly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yodo.errors import YodoError
from yodo.sim.oracle import Oracle, OracleConfig
from yodo.sim.oracle_stage import make_env


@pytest.mark.parametrize("task,options,seed,obstacle", [
    # At 0.1 mm, with bore and shaft at the 1 mm contact offset, gear3 ended on the shaft's top
    # in 1 of 12 seeded episodes (seed 11); at the fit's 10 um offset all 12 go in.
    ("gear_insertion", dict(instance="gear3", clearance_mm=0.1), 2, False),
    # Centred and level, this gear stopped on the shaft's top when bore and shaft met at 1 mm.
    ("gear_insertion", dict(instance="gear2", clearance_mm=0.1), 1817441348, False),
    ("battery_standing", dict(instance="battery4"), 11, False),
    # The first tilted grasp left a wrist joint at its limit: the lift had nowhere to go.
    ("battery_standing", dict(instance="battery7"), 12, False),
    ("battery_assembly", dict(instance="battery5"), 3, False),
    # The cell turned about its axis in the grip on the way to the keypose: levelled in with the
    # hand rolled as planned, a fingertip landed on a side wall's rim and the cell stuck high.
    ("battery_assembly", dict(instance="battery7"), 3, False),
    # A tray near the base with its spring end towards it: the cell's tilt on the way in folded
    # the elbow past its limit from an upright grasp; a grasp tilted by 10 degrees puts it in.
    ("battery_assembly", dict(instance="battery8"), 25, False),
    # The descent to this grasp once swung the elbow into the wall.
    ("battery_standing", dict(instance="battery6"), 5, True),
    # The hold re-measured at this keypose ran the way in into the wrist's limit: chosen again.
    ("battery_standing", dict(instance="battery2"), 1817441348, True),
    # The cell's axis points at the wall: the 45 degree grasps put the wrist into it or out of
    # reach; a 30 degree grasp stands it.
    ("battery_standing", dict(instance="battery6"), 121999420, True),
    # A platform beside the wall: the way down from the keypose, checked against the table
    # alone, brought the forearm down onto the wall.
    ("battery_standing", dict(instance="battery8"), 16, True),
])
def test_oracle_solves_one_episode(assets_dir, task, options, seed, obstacle):
    env = make_env(task, assets_dir=assets_dir, obstacle=obstacle)
    env.reset(seed=seed, options=options)
    result = Oracle(env, OracleConfig(seed=seed)).run()
    assert result["success"], result
    assert result["sim_s"] > 5 and result["plan_s"]
    env.close()


def test_a_planner_out_of_budget_is_a_recorded_failure(assets_dir):
    env = make_env("gear_insertion", assets_dir=assets_dir, obstacle=True)
    env.reset(seed=2, options=dict(instance="gear7", clearance_mm=5.0))
    result = Oracle(env, OracleConfig(seed=2, planner_budget_s=1e-6)).run()
    env.close()
    assert not result["success"] and result["failure_reason"] == "planning_failed", result


def test_unknown_task_is_a_clear_error(assets_dir):
    with pytest.raises(YodoError, match="unknown task 'spoon'"):
        make_env("spoon", assets_dir=assets_dir)


def test_the_tray_goal_keeps_the_hand_upright(assets_dir):
    """Whatever roll the cell has in the grip, the goal turns it about its own axis so that the
    hand stands upright over the tray (its fingers straddle the side walls)."""
    env = make_env("battery_assembly", assets_dir=assets_dir)
    env.reset(seed=0, options=dict(instance="battery5"))
    oracle = Oracle(env, OracleConfig(seed=0))
    for roll_deg in (0.0, 14.0, -30.0, 170.0):
        tcp_T_obj = np.eye(4)
        # Lying across the pads along the TCP's x axis, 9 mm below the TCP, turned by roll.
        tcp_T_obj[:3, :3] = (Rotation.from_euler("y", 90, degrees=True)
                             * Rotation.from_euler("z", roll_deg, degrees=True)).as_matrix()
        tcp_T_obj[:3, 3] = [-0.03, 0.0, 0.009]
        (R,) = oracle.goal_rotations(tcp_T_obj)
        assert np.allclose(R[:3, 2], [1.0, 0.0, 0.0])  # the cell along the tray, flat end first
        rec_R_tcp = R @ tcp_T_obj[:3, :3].T
        assert np.allclose(rec_R_tcp[:, 2], [0.0, 0.0, -1.0], atol=1e-9), roll_deg
    env.close()


def test_the_tilt_into_a_tray_is_the_least_for_the_cell_unless_asked_for_more(assets_dir):
    """The oracle tilts a cell just enough for its far end to clear the far wall; a demonstrator
    asks for more (CatBC keeps the demo's orientation, and stubbier test cells need more)."""
    env = make_env("battery_assembly", assets_dir=assets_dir)
    env.reset(seed=0, options=dict(instance="battery5"))
    oracle = Oracle(env, OracleConfig(seed=0))
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # along the tray

    def tilt_deg(waypoint):  # the cell's axis above the tray's floor
        return np.degrees(np.arcsin(waypoint[2, 2]))

    least = [tilt_deg(w) for w in oracle.insertion_waypoints(R, None)]
    asked = [tilt_deg(w) for w in oracle.insertion_waypoints(R, None, min_tilt_deg=18.0)]
    env.close()
    assert 5.0 < least[0] < 18.0
    assert np.allclose(asked[:3], 18.0) and np.isclose(asked[3], 9.0) and np.isclose(asked[4], 0.0)
    assert np.allclose(least[3:], [least[0] / 2, 0.0])
