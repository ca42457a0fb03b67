"""`yodo bench tracker suite=cell`: the episode plan, one episode end to end, its cache."""

from __future__ import annotations

from collections import Counter

import pytest

from yodo.bench.tracker import run
from yodo.bench.tracker_cell import TASKS, episode_name, episode_plan, parse_options
from yodo.errors import ConfigError


def test_the_plan_covers_every_test_instance_in_both_layouts(assets_dir, built_assets):
    plan = episode_plan(assets_dir, 50, seed=0)
    assert [ep["task"] for ep in plan[:3]] == list(TASKS)  # any first N cover all three
    gears = [e["name"] for e in built_assets["gear"][1]["instances"] if e["split"] == "test"]
    cells = [e["name"] for e in built_assets["battery"][1]["instances"] if e["split"] == "test"]
    seen = Counter((ep["task"], ep["options"]["instance"], ep["obstacle"]) for ep in plan)
    for task, names in (("gear_insertion", gears), ("battery_standing", cells),
                        ("battery_assembly", cells)):
        for name in names:
            assert seen[(task, name, False)] == seen[(task, name, True)] == 1
    clearances = Counter(ep["options"]["clearance_mm"] for ep in plan
                         if ep["task"] == "gear_insertion")
    assert set(clearances) >= {0.1, 0.5, 5.0}
    assert len({episode_name(ep) for ep in plan}) == len(plan)
    assert plan == episode_plan(assets_dir, 50, seed=0)
    with pytest.raises(ConfigError, match="episodes"):
        episode_plan(assets_dir, 51, seed=0)


def test_options_are_checked():
    opts, cfg = parse_options(["suite=cell", "episodes=3", "hand_prior=false", "still_agree=0.8"])
    assert opts.episodes == 3 and not opts.hand_prior and cfg.still_agree == 0.8
    with pytest.raises(ConfigError, match="spoon"):
        parse_options(["spoon=1"])
    with pytest.raises(ConfigError, match="still_agree"):
        parse_options(["still_agree=2"])
    with pytest.raises(ConfigError, match="suite"):
        run(["suite=real"])


def test_one_episode_end_to_end_and_again_from_the_cache(assets_dir, tmp_path):
    args = ["suite=cell", "episodes=1", "workers=1", f"assets={assets_dir}", f"cache={tmp_path}"]
    out = run(args)
    assert out["suite"] == "cell" and out["episodes"] == 1 and out["lost_episodes"] == 0
    for key in ("last_inch_trans_err_mm_mean", "last_inch_trans_err_mm_max",
                "last_inch_rot_err_deg_mean", "last_inch_rot_err_deg_max",
                "transport_trans_err_mm_mean", "approach_trans_err_mm_max", "hz"):
        assert out[key] >= 0, key
    (row,) = out["per_episode"]
    assert row["oracle_success"] and not row["lost"] and row["lost_reason"] == ""
    assert len(list(tmp_path.glob("*.npz"))) == 1
    again = run(args)  # replayed: the same frames, the same track
    strip = lambda r: {k: v for k, v in r.items() if "hz" not in k and "ms_per" not in k}  # noqa
    assert strip(again) == {**strip(out), "per_episode": again["per_episode"]}
    assert again["per_episode"] == out["per_episode"]
