import json

import pytest

from tests.conftest import run_yodo
from yodo.errors import ArtifactError, ConfigError, YodoError
from yodo.trials.runner import Setting, TrialsConfig, placement_seed, read_records, run_stage, validate


@pytest.fixture
def cfg(assets_dir, gear_nunocs_dir, gear_parsed_demo, tmp_path):
    return TrialsConfig(method="ours", task="gear_insertion", tolerance_mm=5.0, instance="gear3",
                        trials=1, assets_dir=str(assets_dir), nunocs_dir=str(gear_nunocs_dir),
                        demo=str(gear_parsed_demo / "parsed.npz"), out=str(tmp_path / "gear3.jsonl"))


def test_placements_depend_on_the_setting_and_trial_alone():
    a = placement_seed(0, "gear_insertion", 0.5, False, "gear3", 2)
    assert a == placement_seed(0, "gear_insertion", 0.5, False, "gear3", 2)  # any method
    others = {placement_seed(0, "gear_insertion", 0.5, False, "gear3", 3),
              placement_seed(0, "gear_insertion", 0.1, False, "gear3", 2),
              placement_seed(0, "gear_insertion", 0.5, True, "gear3", 2),
              placement_seed(0, "gear_insertion", 0.5, False, "gear4", 2),
              placement_seed(1, "gear_insertion", 0.5, False, "gear3", 2)}
    assert a not in others and len(others) == 5


def test_a_gear_trial_runs_end_to_end_and_again_the_same_in_a_job_of_several(cfg, tmp_path):
    run_stage(cfg)
    (first,) = read_records(cfg.out)
    for key in ("success", "failure_reason", "seed", "instance", "tolerance_mm", "layout",
                "phases", "last_inch_s", "start_rot_err_deg", "start_trans_err_mm", "subgoal"):
        assert key in first, key
    assert set(first["phases"]) == {"perception", "grasp", "planning", "catbc"}
    assert first["layout"] == "open" and first["instance"] == "gear3"
    assert (first["study"], first["study_kind"], first["study_changes"]) == ("paper", "paper", [])
    assert first["demo_strategy"] == "human_naive" and set(first["start_placement"]) == {"x_m", "y_m", "axis_deg"}
    assert first["start_trans_err_mm"] < 20.0  # the smoke model: a rough start, still on the gear
    if first["success"]:
        assert first["failure_reason"] is None and first["last_inch_s"] > 0
    # Deterministic: the same placement, motions and outcome again, also after another
    # instance's trial in the same job (the pipeline's jobs run a setting's instances in turn).
    both = TrialsConfig(**{**cfg.__dict__, "instance": None, "instances": ["gear1", "gear3"],
                           "out": str(tmp_path / "both.jsonl"), "study": "depth_noise_x3",
                           "study_kind": "ablation", "study_changes": ["trials:camera.dropout_rate=0.01"]})
    validate(both)
    run_stage(both)
    records = read_records(both.out)
    assert [r["instance"] for r in records] == ["gear1", "gear3"]
    for key in ("seed", "success", "failure_reason", "sim_s", "subgoal", "start_rot_err_deg"):
        assert records[1][key] == first[key], key
    assert records[1]["study"] == "depth_noise_x3" and records[1]["study_changes"] == both.study_changes
    with pytest.raises(ConfigError, match="not both"):
        validate(TrialsConfig(**{**both.__dict__, "instance": "gear3"}))
    with pytest.raises(ConfigError, match="instances"):
        validate(TrialsConfig(**{**both.__dict__, "instances": []}))


def _policy(run):
    class Policy:
        phase, subgoal, timings, last_inch_s, look, tracked, marks = "grasp", 0, {}, None, None, [], {}

        def __init__(self, cell, models, task, seed, settings):
            self.cell, self.settings = cell, settings

        def run(self):
            run(self)

    return Policy


def test_reading_the_truth_inside_a_trial_is_a_recorded_failure(cfg, monkeypatch):
    import yodo.trials.methods as methods

    def peek(policy):  # the env behind the camera is at hand; its truth is not
        policy.cell.observe.__self__.object_pose

    monkeypatch.setitem(methods.METHODS, "ours", methods.Method(_policy(peek), "nunocs", True))
    setting = Setting(cfg)
    try:
        record = setting.trial(0)
    finally:
        setting.env.close()
    assert not record["success"] and record["failure_reason"] == "error"
    assert "object_pose" in record["failure_detail"]


def test_a_trial_that_raises_does_not_take_the_job_down(cfg, monkeypatch):
    import yodo.trials.methods as methods

    def boom(policy):
        raise RuntimeError("the gripper driver crashed")

    monkeypatch.setitem(methods.METHODS, "ours", methods.Method(_policy(boom), "nunocs", True))
    cfg.trials = 2
    run_stage(cfg)
    records = read_records(cfg.out)
    assert len(records) == 2
    assert all(r["failure_reason"] == "error" and "driver crashed" in r["failure_detail"]
               for r in records)


def test_injected_faults_are_recorded_trials_and_the_job_finishes(cfg, monkeypatch):
    """trials.fault.one_in=2: the seeded draw picks its trials, each raises from inside the
    simulation step at its step, and each is a record with reason "error"; the rest run."""
    import yodo.trials.methods as methods
    from yodo.trials.faults import Fault, FaultConfig

    def stand(policy):  # 40 control steps holding the arm where it is
        q = policy.cell.observe().arm_qpos
        for _ in range(40):
            policy.cell.command(q, 0.02)

    monkeypatch.setitem(methods.METHODS, "ours", methods.Method(_policy(stand), "nunocs", True))
    cfg.trials, cfg.fault = 6, FaultConfig(one_in=2, steps=(5, 30))
    validate(cfg)
    run_stage(cfg)
    records = read_records(cfg.out)
    drawn = [Fault(cfg.fault, r["seed"]).drawn for r in records]
    assert len(records) == 6 and 0 < sum(drawn) < 6
    for r, d in zip(records, drawn):
        assert r["fault"]["drawn"] == d and r["fault"]["fired"] == d
        assert (r["failure_reason"] == "error") == d, r
        if d:
            assert f"injected fault at control step {r['fault']['step']}" in r["failure_detail"]
    with pytest.raises(ConfigError, match="fault.one_in"):
        validate(TrialsConfig(**{**cfg.__dict__, "fault": FaultConfig(one_in=-1)}))


def test_a_keypoint_without_depth_is_recorded_as_its_own_failure_reason(cfg, monkeypatch):
    import yodo.trials.methods as methods
    from yodo.baselines.don.match import KeypointNoDepth

    def no_depth(policy):  # DON's match of a keypoint on a pixel the camera had no depth for
        raise KeypointNoDepth("DON's match of keypoint 'bore_top' falls on pixel [3, 4], which has no depth")

    monkeypatch.setitem(methods.METHODS, "ours", methods.Method(_policy(no_depth), "nunocs", True))
    setting = Setting(cfg)
    try:
        record = setting.trial(0)
    finally:
        setting.env.close()
    assert not record["success"] and record["failure_reason"] == "keypoint_no_depth"
    assert "no depth" in record["failure_detail"]


def test_bad_settings_get_one_clear_error(cfg, tmp_path):
    with pytest.raises(ConfigError, match="unknown method 'kpam3'"):
        validate(TrialsConfig(**{**cfg.__dict__, "method": "kpam3"}))
    with pytest.raises(ConfigError, match="clearance"):
        validate(TrialsConfig(**{**cfg.__dict__, "tolerance_mm": None}))
    with pytest.raises(ArtifactError, match="parse_demo"):
        Setting(TrialsConfig(**{**cfg.__dict__, "demo": str(tmp_path / "none.npz")}))
    with pytest.raises(ConfigError, match="not a test instance"):
        Setting(TrialsConfig(**{**cfg.__dict__, "instance": "gear_train01"}))


def test_a_demo_of_another_task_is_refused(cfg):
    with pytest.raises(YodoError, match="is of gear_insertion, not battery_standing"):
        Setting(TrialsConfig(**{**cfg.__dict__, "task": "battery_standing", "tolerance_mm": None,
                                "instance": "battery3"}))


def test_the_policy_settings_reach_the_policy_and_every_record(cfg, monkeypatch):
    import yodo.trials.methods as methods
    from yodo.policy.yodo_policy import YodoPolicyConfig

    seen = []
    monkeypatch.setitem(methods.METHODS, "ours", methods.Method(
        _policy(lambda policy: seen.append(policy.settings)), "nunocs", True))
    cfg.policy = YodoPolicyConfig(hold_slip_deg=None, speed_m_s=0.05)
    validate(cfg)
    run_stage(cfg)
    (record,) = read_records(cfg.out)
    assert seen[0].hold_slip_deg is None and seen[0].speed_m_s == 0.05
    assert record["policy_changes"] == {"hold_slip_deg": None, "speed_m_s": 0.05}
    # What the method or the trial decides is not a setting.
    for bad, key in ((dict(tracking=False), "policy.tracking"), (dict(seed=3), "policy.seed"),
                     (dict(insert_speed_m_s=0.0), "policy.insert_speed_m_s"),
                     (dict(anchor_transfer="centre"), "policy.anchor_transfer")):
        with pytest.raises(ConfigError, match=key):
            validate(TrialsConfig(**{**cfg.__dict__, "policy": YodoPolicyConfig(**bad)}))


def test_the_cli_names_a_bad_policy_setting_in_one_line(cfg):
    for arg, says in (("policy.hold_slip_degs=3", "hold_slip_degs"),
                      ("policy.speed_m_s=-0.1", "policy.speed_m_s: must be > 0")):
        r = run_yodo("trials", "method=ours", "task=gear_insertion", "tolerance_mm=0.5",
                     "instance=gear3", f"demo={cfg.demo}", f"out={cfg.out}", arg)
        assert r.returncode != 0 and says in r.stderr, r.stderr
        assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1, r.stderr


def test_the_cli_names_a_bad_method_in_one_line(cfg):
    r = run_yodo("trials", "method=kpam3", "task=gear_insertion", "tolerance_mm=0.5",
                 "instance=gear3", f"demo={cfg.demo}", f"out={cfg.out}")
    assert r.returncode != 0 and "unknown method 'kpam3'" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1, r.stderr


def test_corrupt_records_name_the_rule(tmp_path):
    bad = tmp_path / "x.jsonl"
    bad.write_text('{"success": true}\n{not json\n')
    with pytest.raises(ArtifactError, match="rule 'trials'"):
        read_records(bad)
    good = tmp_path / "y.jsonl"
    good.write_text(json.dumps({"success": True}) + "\n")
    assert read_records(good) == [{"success": True}]
