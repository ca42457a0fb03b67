"""`yodo bench receptacle` end to end: one cell scene per task."""

from __future__ import annotations

from yodo.bench.receptacle import run


def test_one_scene_per_task_within_the_issue_bounds(assets_dir):
    out = run(["scenes=1", f"assets={assets_dir}"])
    assert out["scenes"] == 3 and out["failures"] == 0
    assert {r["kind"] for r in out["per_scene"]} == {"shaft", "platform", "battery_tray"}
    assert out["trans_err_mm_max"] <= 1.0 and out["rot_err_deg_max"] <= 1.0
