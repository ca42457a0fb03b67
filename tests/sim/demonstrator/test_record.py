import json

import numpy as np
import pytest

from yodo.demo.video import DemoVideo
from yodo.errors import ConfigError, YodoError
from yodo.sim.demonstrator.record import RecordDemoConfig, record, validate


def test_a_human_demo_is_recorded_with_its_truth_apart(gear_demo_dir):
    video = DemoVideo.load(gear_demo_dir / "video.npz")
    truth = np.load(gear_demo_dir / "ground_truth.npz")
    summary = json.loads((gear_demo_dir / "record.json").read_text())
    assert summary["success"] and bool(truth["success"])
    assert video.meta["object"].startswith("gear_train") and video.meta["demonstrator"] == "human"
    assert not video.robot  # a person's hand has no joint log
    with np.load(gear_demo_dir / "video.npz") as z:  # nothing of the truth in the video
        assert not {"object_pose", "hand_pose", "phase", "mask0"} & set(z.files)
    assert len(video) == len(truth["object_pose"]) and np.allclose(np.diff(video.t), 0.1, atol=0.021)
    # The first frame shows the object alone on the table: the hand is well clear of it.
    gap = np.linalg.norm(truth["hand_pose"][0][:3, 3] - truth["object_pose"][0][:3, 3])
    assert gap > 0.1 and truth["visible_px"][0] == truth["mask0"].sum() > 100
    assert list(dict.fromkeys(truth["phase"])) == ["approach", "grasp", "transport", "last_inch",
                                                   "release"]
    # The hand occludes the object at some point, as a person's does.
    assert truth["visible_px"].min() < 0.9 * truth["visible_px"][0]
    # Human: tremor in the hand's true path.
    assert 0.3 < summary["motion"]["tremor_mm_p95"] < 1.2


@pytest.mark.parametrize("task,strategy,match", [
    ("battery_standing", "human_pivot", "does not fit"),
    ("gear_insertion", "fly", "no strategy"),
    ("spoon_stacking", "human_naive", "unknown task"),
])
def test_a_strategy_must_fit_its_task(task, strategy, match):
    with pytest.raises(ConfigError, match=match):
        validate(RecordDemoConfig(task=task, strategy=strategy, out_dir="x"))


def test_the_demo_object_is_a_training_object(assets_dir, tmp_path):
    with pytest.raises(ConfigError, match="test instance.*training object"):
        record(RecordDemoConfig(task="gear_insertion", strategy="human_naive", instance="gear1",
                                assets_dir=str(assets_dir), out_dir=str(tmp_path)))


def test_a_demo_that_keeps_failing_is_an_error(assets_dir, tmp_path, monkeypatch):
    from yodo.sim.tasks.gear_insertion import GearInsertionEnv

    monkeypatch.setattr(GearInsertionEnv, "verdict", lambda self: (False, "dropped"))
    with pytest.raises(YodoError, match="no successful .* in 2 attempts .*seed 0: dropped; seed 1"):
        record(RecordDemoConfig(task="gear_insertion", strategy="human_naive", attempts=2,
                                assets_dir=str(assets_dir), out_dir=str(tmp_path)))
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_person_tilts_a_cell_well_in_and_presses_it_onto_the_tray_floor(assets_dir):
    """The assembly demo goes in tilted by a person's angle, not the least its cell needs
    (CatBC keeps the demo's orientation), and ends with the levelled cell pressed below the
    oracle's last waypoint before letting go (a cell let go above the floor stays wedged)."""
    from yodo.sim.demonstrator.strategies import HUMAN_CELL_TILT_DEG, PRESS_DOWN_M, human_path
    from yodo.sim.oracle import Oracle
    from yodo.sim.oracle_stage import make_env

    env = make_env("battery_assembly", assets_dir=assets_dir)
    env.reset(seed=0, options=dict(instance="cell_a"))
    path, obj_T_grip, _ = human_path(env, "human_naive", np.random.default_rng(0))
    rec_T_world = np.linalg.inv(env.receptacle_pose)
    release = next(t for t, name in path.events if name == "release")
    held = rec_T_world @ path.pose(release - 1e-6, tremor=False) @ np.linalg.inv(obj_T_grip)
    tilts = [np.degrees(np.arcsin((rec_T_world @ s.end @ np.linalg.inv(obj_T_grip))[2, 2]))
             for s in path.segments]
    last = Oracle(env).insertion_waypoints(held[:3, :3], None)[-1]
    env.close()
    assert np.isclose(max(tilts), HUMAN_CELL_TILT_DEG, atol=0.1)
    assert np.isclose(held[2, 3], last[2, 3] - PRESS_DOWN_M, atol=1e-6)
    assert np.isclose(held[2, 2], 0.0, atol=1e-6)  # levelled
