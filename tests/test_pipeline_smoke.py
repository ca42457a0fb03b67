"""The Snakemake DAG end to end at the smoke profile, plus dry-runs and lint of both configs."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

SNAKEMAKE = [sys.executable, "-m", "snakemake"]


def _env():
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def _snakemake(*args, cwd, timeout=1800):
    """Snakemake in cwd; the timeout only guards against a hang (the smoke takes about 5 min on
    two cores), and names the jobs that were running when it struck."""
    try:
        return subprocess.run([*SNAKEMAKE, *args], cwd=cwd, env=_env(), capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired as e:
        err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        lines = err.splitlines()
        started = [ln for ln in lines if ln.startswith("rule ") or ln.startswith("localrule ")]
        finished = sum("Finished jobid" in ln for ln in lines)
        pytest.fail(f"snakemake {' '.join(args)} ran past {timeout} s: {finished} of {len(started)} "
                    f"started jobs finished; the last lines:\n" + "\n".join(lines[-40:]))


def copy_workflow(wd: Path) -> Path:
    """A copy of the workflow files in wd, so that a run there writes nowhere in the checkout."""
    shutil.copy(REPO / "Snakefile", wd / "Snakefile")
    shutil.copytree(REPO / "workflow", wd / "workflow")
    shutil.copytree(REPO / "profiles", wd / "profiles")  # the default profile, read from here
    shutil.copytree(REPO / "conf" / "pipeline", wd / "conf" / "pipeline")
    shutil.copytree(REPO / "conf" / "category", wd / "conf" / "category")  # the test instances
    shutil.copytree(REPO / "data", wd / "data")  # the paper's figures, for the tables
    return wd


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return copy_workflow(tmp_path_factory.mktemp("smoke"))


@pytest.mark.parametrize("configfile", ["conf/pipeline/default.yaml", "conf/pipeline/smoke.yaml"])
def test_dry_run_is_clean(workdir, configfile):
    r = _snakemake("-n", "--cores", "2", "--configfile", configfile, cwd=workdir)
    assert r.returncode == 0, r.stderr
    assert "rule assets" in r.stdout + r.stderr


def _commands(r, stage):
    prefix = f"Shell command: yodo {stage} "
    return [ln[len(prefix):] for ln in (r.stdout + r.stderr).splitlines() if ln.startswith(prefix)]


def test_the_default_dag_runs_every_study_on_the_artifacts_it_changes(workdir):
    """The smoke runs only a study that overrides the trials; this checks, in the default
    config's DAG, that a NUNOCS study trains its own net and parses with it, that a parse study
    parses again with the paper's net, that a record study records its demo again, and that
    each one's trials load exactly those."""
    r = _snakemake("-n", "-p", "--cores", "2", "--configfile", "conf/pipeline/default.yaml", cwd=workdir)
    assert r.returncode == 0, r.stderr[-3000:]
    train = [c for c in _commands(r, "train-nunocs") if "studies/nunocs_regression/" in c]
    assert len(train) == 2 and all("nunocs.head=regression" in c for c in train)
    parse = {c.split("out_dir=")[1].split()[0]: c for c in _commands(r, "parse-demo")}
    own = parse["results/studies/nunocs_regression/demos/gear_insertion/human_naive"]
    assert "nunocs_dir=results/studies/nunocs_regression/nunocs " in own
    again = parse["results/studies/no_attention/demos/gear_insertion/human_naive"]
    assert "nunocs_dir=results/nunocs " in again and "anchor=origin" in again
    assert not any("studies/depth_noise_x3" in c for c in parse)
    trials = {c.split(" out=")[1].split()[0]: c for c in _commands(r, "trials")}
    t = trials["results/trials/nunocs_regression/ours/gear_insertion/0.5_open.jsonl"]
    assert "nunocs_dir=results/studies/nunocs_regression/nunocs " in t
    assert "demo=results/studies/nunocs_regression/demos/gear_insertion/human_naive/parsed.npz" in t
    t = trials["results/trials/depth_noise_x3/ours/gear_insertion/0.5_open.jsonl"]
    assert "nunocs_dir=results/nunocs " in t and "demo=results/demos/gear_insertion/human_naive/parsed.npz" in t
    assert "camera.depth_noise_sigma_m=0.0006" in t
    # A record study records its demo again with its overrides (each key once), parses that
    # video, and its trials imitate that parse; the paper's demos keep the paper's settings.
    record = {c.split("out_dir=")[1].split()[0]: c for c in _commands(r, "record-demo")}
    mine = record["results/studies/demo_shaft_0p1mm/demos/gear_insertion/human_naive"]
    assert "clearance_mm=0.1 " in mine and mine.count("clearance_mm=") == 1
    assert "clearance_mm=0.5 " in record["results/demos/gear_insertion/human_naive"]
    assert "demo_dir=results/studies/demo_shaft_0p1mm/demos/gear_insertion/human_naive " in \
        parse["results/studies/demo_shaft_0p1mm/demos/gear_insertion/human_naive"]
    t = trials["results/trials/demo_shaft_0p1mm/ours/gear_insertion/0.1_open.jsonl"]
    assert "demo=results/studies/demo_shaft_0p1mm/demos/gear_insertion/human_naive/parsed.npz" in t


def test_lint_leaves_only_the_justified_conda_lint(workdir):
    r = _snakemake("--lint", cwd=workdir)
    lints = [ln.strip() for ln in (r.stdout + r.stderr).splitlines() if ln.strip().startswith("* ")]
    assert lints and all("conda environment or container" in ln for ln in lints), lints


def test_bad_pipeline_config_is_rejected(workdir):
    r = _snakemake("-n", "--cores", "2", "--config", "categories=[spoon]", cwd=workdir)
    assert r.returncode != 0
    ours = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.startswith("yodo:")]
    assert ours == ["yodo: pipeline config: categories[0]: 'spoon' is not one of ['gear', 'battery']"], r.stderr
    assert "Traceback" not in r.stderr and "Failed validating" not in r.stderr


def test_smoke_dag_runs_end_to_end(workdir):
    r = _snakemake("--cores", "2", "--configfile", "conf/pipeline/smoke.yaml", cwd=workdir)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    results = workdir / "results" / "smoke"
    for category in ("gear", "battery"):
        manifest = json.loads((results / "assets" / category / "manifest.json").read_text())
        assert manifest["category"] == category and manifest["counts"]["test"] > 0
        assert (results / "logs" / "assets" / f"{category}.log").stat().st_size > 0
        assert (results / "benchmarks" / "assets" / f"{category}.tsv").exists()
        # Hydra's run dir is pinned beside the rule's output, which appears only whole.
        assert (results / "assets" / ".hydra_run" / category / "config" / "config.yaml").exists()
        assert not list((results / "assets").glob(".*.partial"))
        # datagen -> train -> eval at the smoke profile.
        data = json.loads((results / "nunocs" / category / "data_train" / "manifest.json").read_text())
        assert data["split"] == "train" and data["samples"] == 60
        assert (results / "nunocs" / category / "model.pt").stat().st_size > 0
        metrics = json.loads((results / "nunocs" / category / "metrics.json").read_text())
        assert metrics["n_test_views"] == 20
        start = metrics["cell_start"]  # the method's own first look at cell scenes
        assert start["views"] == 2 and {"rot_err_deg_median", "lateral_err_mm_median",
                                         "flip_fraction"} <= set(start)
        assert not set(metrics["test_instances"]) & set(data["instances"])
        for key in ("rot_err_deg_median", "trans_err_mm_median", "scale_err_pct_median", "acc_5deg_5mm"):
            assert key in metrics
        for rule in ("datagen", "datagen_eval", "train_nunocs", "eval_nunocs"):
            assert (results / "logs" / rule / f"{category}.log").exists()
            assert (results / "benchmarks" / rule / f"{category}.tsv").exists()
    # The privileged oracle, one seeded episode per task, the gear's across the wall.
    summary = json.loads((results / "oracle" / "summary.json").read_text())
    rows = {(r["task"], r["tolerance_mm"], r["obstacle"]): r for r in summary["rows"]}
    assert summary["oracle"] is True and len(rows) == 3
    for key in (("gear_insertion", 0.1, True), ("battery_standing", None, False),
                ("battery_assembly", None, False)):
        assert rows[key]["episodes"] == 1 and rows[key]["success_rate"] == 1.0, rows[key]
    assert (results / "logs" / "oracle" / "summary.log").exists()
    # One demonstration recorded, parsed without its ground truth, and the parse scored.
    demo = results / "demos" / "gear_insertion" / "human_naive"
    record = json.loads((demo / "record.json").read_text())
    assert record["success"] and record["object"].startswith("gear_train")
    parse = json.loads((demo / "parse_metrics.json").read_text())
    assert parse["demo_success"] and parse["frames_lost"] == 0 and parse["n_subgoals"] >= 5
    assert parse["pos_err_mm_median"] < 2.0 and abs(parse["keypose_distance_m"] - 0.05) < 0.005
    assert (demo / "parse.png").stat().st_size > 0
    for rule in ("record_demo", "parse_demo", "score_demo"):
        assert (results / "logs" / rule / "gear_insertion_human_naive.log").exists()
    # One trial of the method per task, from the trial records to the tables.
    for task, setting, instance in (("gear_insertion", "5.0_open", "gear3"),
                                    ("battery_standing", "none_open", "battery3"),
                                    ("battery_assembly", "none_open", "battery3")):
        path = results / "trials" / "paper" / "ours" / task / f"{setting}.jsonl"
        (record,) = [json.loads(ln) for ln in path.read_text().splitlines()]  # one instance, one trial
        assert record["task"] == task and record["instance"] == instance
        assert isinstance(record["success"], bool) and "phases" in record, record
        assert record["failure_reason"] != "error", record["failure_detail"]
    # The keypoint baselines: scans of the training instances, a net per category and variant
    # with its own accuracy on test instances in cell scenes, and one trial of each method.
    for category in ("gear", "battery"):
        scans = json.loads((results / "baselines" / "data" / category / "manifest.json").read_text())
        assert scans["split"] == "train" and scans["images"] > 0
        for variant in ("kpam", "kpam2"):
            kp = json.loads((results / "baselines" / variant / category / "metrics.json").read_text())
            assert kp["n_test_views"] + kp["failures"] == 2 and "keypoint_err_mm_median" in kp
            assert ("axis_err_deg_median" in kp) == (variant == "kpam2")
    # DON: a descriptor net per category, each task's keypoints given on its demo, and the
    # matches' own accuracy on the test instances.
    for task in ("gear_insertion", "battery_standing", "battery_assembly"):
        ref = json.loads((results / "baselines" / "don" / "keypoints" / f"{task}.json").read_text())
        assert ref["task"] == task and len(ref["descriptors"]) == 2 and len(ref["descriptors"][0]) == 3
    for category in ("gear", "battery"):
        don = json.loads((results / "baselines" / "don" / category / "metrics.json").read_text())
        assert don["n_test_views"] + don["failures"] == 2 * len(don["per_task"])
        if don["n_test_views"]:
            assert {"match_err_mm_median", "match_err_mm_p90", "within_5mm"} <= set(don)
    for method, task, setting, instance in (("kpam", "gear_insertion", "5.0_open", "gear3"),
                                            ("don_bc", "gear_insertion", "5.0_open", "gear3"),
                                            ("kpam2_bc", "battery_standing", "none_open", "battery3")):
        path = results / "trials" / "paper" / method / task / f"{setting}.jsonl"
        (record,) = [json.loads(ln) for ln in path.read_text().splitlines()]
        assert record["method"] == method and record["instance"] == instance
        assert isinstance(record["success"], bool)
        assert record["failure_reason"] != "error", record["failure_detail"]
    table = (results / "tables" / "trials.md").read_text()
    for title in ("Gear insertion", "Battery standing", "Battery assembly"):
        assert f"## {title}" in table
    assert (results / "tables" / "trials.csv").exists()
    # Tables I-III in the paper's layout: the smoke's methods with their records, the rest "not run".
    paper = (results / "paper" / "tables.md").read_text()
    for number in ("I", "II", "III"):
        assert f"## Table {number}:" in paper
        assert "\\toprule" in (results / "paper" / f"table_{number}.tex").read_text()
    summary = json.loads((results / "paper" / "summary.json").read_text())["rows"]
    ran = {(r["table"], r["method"]) for r in summary if r["trials"]}
    assert ("III", "don_bc") in ran and ("I", "kpam2_bc") in ran and ("II", "kpam") not in ran
    for fig in ("fig5a_placements", "fig5b_strategies", "fig5c_last_inch", "fig5d_obstacles", "fig5e_disturbance"):
        assert (results / "paper" / f"{fig}.png").stat().st_size > 0
    # A study that only overrides the trials reuses the paper's artifacts and is compared with
    # the default (the studies that retrain or parse again: test_the_default_dag_runs_every_study).
    assert not (results / "studies").exists()
    path = results / "trials" / "disturbance" / "ours" / "gear_insertion" / "5.0_open.jsonl"
    (record,) = [json.loads(ln) for ln in path.read_text().splitlines()]
    assert (record["study"], record["study_kind"], record["study_changes"]) == (
        "disturbance", "disturbance", ["trials:disturbance.enabled=true", "trials:camera.depth_noise_sigma_m=0.0006"])
    assert record["failure_reason"] != "error", record["failure_detail"]
    assert record["disturbance"] is not None
    # Seeded faults: the drawn trials are records with reason error and the message, the job
    # finished its other trials, and the tables list exactly the trials that raised.
    path = results / "trials" / "faults" / "ours" / "battery_standing" / "none_open.jsonl"
    records = [json.loads(ln) for ln in path.read_text().splitlines()]
    assert [r["trial"] for r in records] == [0, 1, 2]
    # A drawn fault fires only if the trial reaches its control step (one that fails planning
    # first never does), so the reason is error exactly when it fired.
    for r in records:
        assert r["fault"]["drawn"] or not r["fault"]["fired"], r
        assert (r["failure_reason"] == "error") == r["fault"]["fired"], r
    raised = [r for r in records if r["fault"]["fired"]]
    assert 0 < len(raised) < len(records)
    assert all("injected fault at control step" in r["failure_detail"] for r in raised)
    listed = paper.split('## Trials that raised (failure reason "error")')[1]
    assert listed.count("injected fault at control step") == len(raised)
    compared = json.loads((results / "paper" / "summary.json").read_text())["studies"]
    assert {(r["kind"], r["study"]) for r in compared} == {("disturbance", "default"), ("disturbance", "disturbance")}
    runtimes = (results / "paper" / "runtimes.md").read_text()
    assert "| trials |" in runtimes and "| all jobs |" in runtimes
    again = _snakemake("-n", "--cores", "2", "--configfile", "conf/pipeline/smoke.yaml", cwd=workdir)
    assert "Nothing to be done" in again.stdout + again.stderr
    # The HTML report: the tables, figures and ablations with their captions.
    r = _snakemake("--configfile", "conf/pipeline/smoke.yaml", "--report", "results/smoke/report.html", cwd=workdir)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (results / "report.html").stat().st_size > 10000


@pytest.mark.browser
def test_the_report_renders_in_chromium(workdir, tmp_path):
    """The smoke run's HTML report in a real browser (skipped where Chromium is not installed:
    `make report` installs it)."""
    from yodo.report.browser import check

    report = workdir / "results" / "smoke" / "report.html"
    if shutil.which("chromium") is None or not report.is_file():
        pytest.skip("needs Chromium and the smoke run's report (test_smoke_dag_runs_end_to_end)")
    found = check(report, tmp_path)
    shown = {c: {e: v for e, v in entries.items() if v.get("shown")} for c, entries in found.items()}
    assert len(shown["Tables I-III"]) == 4 and all(v["table_rows"] >= 3 for v in shown["Tables I-III"].values())
    figures = [v for v in shown["Fig. 5"].values() if v["kind"] == "figure"]
    assert len(figures) == 5 and all(v["image_px"][0] > 300 for v in figures)
    assert len(shown["Ablations"]) == 1 and len(shown["Running time"]) == 1
