"""The CLI: help, one-line errors for bad input, and the stage's config validation."""

import json

import pytest

from tests.conftest import run_yodo


def test_help_lists_stages_and_benchmarks():
    r = run_yodo("--help")
    assert r.returncode == 0
    assert "assets" in r.stdout and "bench" in r.stdout and "camera" in r.stdout


@pytest.mark.parametrize("args,needle", [
    (["assets", "category=spoon"], "known categories: battery, gear"),
    (["assets", "gear.teeth=3"], "gear.teeth"),
    (["assets", "gear.bore_diameter_mm=40"], "gear.bore_diameter_mm"),
    (["assets", "gear.teeth=abc"], "gear.teeth"),
    (["assets", "no_such_key=1"], "no_such_key"),
    (["assets", "receptacles.spring_seated_length_mm=9"], "receptacles.spring_seated_length_mm"),
    (["nope"], "unknown stage"),
    (["bench", "nope"], "unknown benchmark"),
])
def test_bad_input_is_one_readable_line(tmp_path, args, needle):
    r = run_yodo(*args, f"out_dir={tmp_path}" if args[0] == "assets" else "--")
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert needle in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "manifest.json").exists()


def test_cfg_job_prints_the_config_it_would_run():
    """Hydra's flags and their values are not overrides; the oracle's default output names the
    layout as the pipeline's rule does."""
    r = run_yodo("oracle", "--cfg", "job", "--resolve", "task=battery_standing", "obstacle=true")
    assert r.returncode == 0, r.stderr
    assert "out: results/oracle/settings/battery_standing_none_wall.json" in r.stdout
    r = run_yodo("oracle", "--cfg", "job", "--resolve", "task=gear_insertion", "tolerance_mm=0.1")
    assert "out: results/oracle/settings/gear_insertion_0.1_open.json" in r.stdout, r.stderr


def test_custom_gear_instance(tmp_path):
    r = run_yodo("assets", "category=gear", "custom=true", "gear.teeth=24", "gear.module_mm=1.5",
                 f"out_dir={tmp_path}/custom_gear", f"hydra.run.dir={tmp_path}/.hydra_run")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "custom_gear" / "manifest.json").read_text())
    assert [i["name"] for i in m["instances"]] == ["custom_gear"]
    assert m["instances"][0]["params"]["teeth"] == 24
    assert len([r for r in m["receptacles"] if r["kind"] == "shaft"]) == 3
