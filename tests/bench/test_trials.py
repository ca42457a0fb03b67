"""`yodo bench trials` end to end: one trial of the method on a gear, at the smoke profile."""

import pytest

from yodo.bench.trials import run
from yodo.errors import ConfigError


def test_trials_bench_reports_wall_time_per_trial_and_phase(assets_dir, gear_nunocs_dir,
                                                           gear_parsed_demo):
    out = run(["per_task=1", "tasks=gear_insertion", f"assets={assets_dir}",
               f"nunocs={gear_nunocs_dir}", f"demos={gear_parsed_demo.parent.parent}"])
    assert out["trials"] == 1 and out["cores"] == 1
    assert 0 < out["trial_wall_s_median"] <= out["trial_wall_s_p90"]
    assert set(out["phases"]) == {"perception", "grasp", "planning", "catbc"}
    assert out["phases"]["perception"]["wall_s_median"] > 0
    assert [r["instance"] for r in out["per_task"]["gear_insertion"]] == ["gear1"]


def test_trials_bench_rejects_what_it_does_not_know():
    with pytest.raises(ConfigError, match="tasks"):
        run(["tasks=peg_in_hole"])
    with pytest.raises(ConfigError, match="method"):
        run(["method=kpam3"])
