"""`yodo bench envs`: every requested env and mode stepped, each controller timed."""

from __future__ import annotations

import pytest

from yodo.bench.envs import run
from yodo.errors import ConfigError


def test_envs_bench_reports_steps_per_second_per_mode_and_controller(assets_dir):
    out = run(["steps=5", "repeats=2", "envs=battery_standing", "modes=state,sensor_data",
               f"assets={assets_dir}"])
    assert set(out["steps_per_s"]) == set(out["steps_per_s_cpu_gym"]) == {"state", "sensor_data"}
    rates = out["by_env"]["battery_standing"]
    assert all(r["env"] > 0 and r["cpu_gym"] > 0 and r["reset_s"] > 0 for r in rates.values())
    assert all(0 < r["physics_share"] < 1 for r in rates.values())
    assert out["steps_per_s"]["state"] == rates["state"]["env"]
    assert out["steps_per_s_cpu_gym"]["state"] == rates["state"]["cpu_gym"]
    assert set(out["by_controller"]) == {"pd_joint_pos", "pd_joint_delta_pos", "pd_ee_delta_pose"}


@pytest.mark.parametrize("args", [["modes=rgbd"], ["envs=peg_insertion"], ["control=pd_ee_pose"],
                                  ["steps=0"], ["repeats=0"], ["step=5"]])
def test_envs_bench_rejects_what_it_does_not_know(args):
    with pytest.raises(ConfigError):
        run(args)
