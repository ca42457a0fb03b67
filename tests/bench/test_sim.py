"""`yodo bench sim` end to end: one oracle episode per task, across the wall."""

from __future__ import annotations

import pytest

from yodo.bench.sim import run
from yodo.errors import ConfigError


def test_sim_bench_reports_the_cell_and_the_planner(assets_dir):
    out = run(["episodes=1", f"assets={assets_dir}"])
    assert out["episodes"] == 2 and out["oracle_success_rate"] == 1.0, out["oracle_failures"]
    assert out["plans"] >= 2 and 0 < out["rrt_plan_s_median"] <= out["rrt_plan_s_p90"]
    # The cell's own figure leaves the oracle's planning and IK out; the others add them.
    assert out["real_time_factor"] > out["real_time_factor_with_planning"] \
        > out["real_time_factor_with_planning_and_reset"] > 0
    closed, opened = out["real_time_factor_gripper_closed"], out["real_time_factor_gripper_open"]
    assert closed["sim_s"] + opened["sim_s"] == pytest.approx(out["sim_s"])
    # Carrying and inserting cost more per simulated second than reaching with an open hand.
    assert closed["wall"] < out["real_time_factor"] < opened["wall"]
    assert set(out["real_time_factor_by_task"]) == {"gear_insertion", "battery_standing"}


def test_sim_bench_rejects_unknown_options():
    with pytest.raises(ConfigError):
        run(["episode=1"])
