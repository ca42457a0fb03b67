"""`yodo bench planner` runs end to end and reports what `yodo bench sim` reads."""

from __future__ import annotations

import pytest

from yodo.bench.planner import run
from yodo.errors import ConfigError


def test_planner_bench_reports_its_figures():
    out = run(["queries=2", "checks=50", "seed=3"])
    for key in ("rrt_plan_s_median", "rrt_plan_s_p90", "success_rate", "collision_check_us",
                "ik_ms_median"):
        assert out[key] is not None and out[key] >= 0, key
    assert out["queries"] == 2 and out["paths_in_collision"] == 0
    assert out["planner"] == "ompl aorrtc"


def test_planner_bench_rejects_unknown_options():
    with pytest.raises(ConfigError):
        run(["nope=1"])
