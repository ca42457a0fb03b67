"""Kill and resume: ``kill -9`` of Snakemake and all its jobs inside data generation, inside
training and inside a trial job, then the same command again, until it finishes. Nothing that
a killed job left half-written is taken as complete, and no job that had finished is redone.
The artifacts it ends with are byte for byte the uninterrupted smoke run's (the records' wall
times aside): determinism across two runs, and across --cores 1 (here) and --cores 2 (there)."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.test_pipeline_smoke import SNAKEMAKE, _env, copy_workflow

TARGET = "results/smoke/trials/paper/ours/gear_insertion/5.0_open.jsonl"
COMMAND = [*SNAKEMAKE, TARGET, "--cores", "1", "--configfile", "conf/pipeline/smoke.yaml"]
# Where each kill strikes: the job's log has appeared, its benchmark (written when it ends) not.
# The smoke's one gear trial ran whole in under 6 s on a fast host (2026-12-24): 2 s is inside
# its start-up (the imports alone take longer) wherever it runs.
KILL_POINTS = [("datagen", "gear", 3.0), ("train_nunocs", "gear", 2.0),
               ("trials", "paper/ours/gear_insertion_5.0_open", 2.0)]


def _without_wall_times(record):
    if isinstance(record, dict):
        return {k: _without_wall_times(v) for k, v in record.items() if "wall" not in k}
    return record


def _same_as_the_smoke_run(resumed: Path, smoke: Path) -> list[str]:
    """The files of the resumed run (artifacts of the gear chain) that differ from the smoke run's."""
    from yodo.trials.runner import read_records

    differ, compared = [], 0
    for sub in ("assets/gear", "nunocs/gear/data_train", "nunocs/gear/model.pt",
                "demos/gear_insertion/human_naive"):
        for f in [resumed / sub] if (resumed / sub).is_file() else sorted((resumed / sub).rglob("*")):
            if f.is_dir() or any(part.startswith(".hydra_run") for part in f.parts) or f.suffix == ".json":
                continue  # Hydra's snapshots name the run dir; manifests carry timings
            compared += 1
            if f.read_bytes() != (smoke / f.relative_to(resumed)).read_bytes():
                differ.append(str(f.relative_to(resumed)))
    assert compared > 20, compared
    a, b = (read_records(d.parent.parent / TARGET) for d in (resumed, smoke))
    if [_without_wall_times(r) for r in a] != [_without_wall_times(r) for r in b]:
        differ.append(TARGET)
    return differ


def _tree(pid: int) -> list[int]:
    """pid and all its descendants (Snakemake starts its jobs in sessions of their own)."""
    children: dict[int, list[int]] = {}
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            try:
                with open(f"/proc/{entry.name}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(children.get(p, []))
    return out


def _run_until_killed(wd: Path, rule: str, name: str, delay_s: float) -> dict[str, float]:
    """Start the command, kill -9 its whole tree delay_s after the job's log appears; return
    the benchmark files (the finished jobs) with their mtimes at the kill."""
    results = wd / "results" / "smoke"
    log = results / "logs" / rule / f"{name}.log"
    bench = results / "benchmarks" / rule / f"{name}.tsv"
    p = subprocess.Popen(COMMAND, cwd=wd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 600
        while not log.exists():
            assert p.poll() is None, f"the run ended (exit {p.returncode}) before job {rule} {name} started"
            assert time.monotonic() < deadline, f"job {rule} {name} never started"
            time.sleep(0.2)
        time.sleep(delay_s)
        assert not bench.exists(), f"job {rule} {name} finished before the kill; kill it sooner"
        finished = {str(b): b.stat().st_mtime for b in (results / "benchmarks").rglob("*.tsv")}
        for pid in reversed(_tree(p.pid)):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    finally:
        p.kill()
        p.wait()
    time.sleep(0.5)
    return finished


@pytest.fixture(scope="module")
def wd(tmp_path_factory):
    return copy_workflow(tmp_path_factory.mktemp("resume"))


def test_killed_anywhere_the_same_command_resumes_and_redoes_no_finished_job(wd):
    from yodo.nunocs.infer import load_model
    from yodo.trials.runner import read_records

    kills = []
    for rule, name, delay in KILL_POINTS:
        finished = _run_until_killed(wd, rule, name, delay)
        assert (wd / ".snakemake" / "locks").is_dir() and any((wd / ".snakemake" / "locks").iterdir())
        kills.append((rule, finished))
    r = subprocess.run(COMMAND, cwd=wd, env=_env(), capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "removed the locks of a Snakemake run that was killed" in r.stdout + r.stderr
    for rule, finished in kills:  # every job that had finished before a kill kept its outputs
        redone = [b for b, t in finished.items() if Path(b).stat().st_mtime != t]
        assert not redone, f"after the kill inside {rule}, finished jobs were redone: {redone}"
    results = wd / "results" / "smoke"
    for rule, name, _ in KILL_POINTS:  # and every killed job ran again, whole
        assert (results / "benchmarks" / rule / f"{name}.tsv").exists()
    data = json.loads((results / "nunocs" / "gear" / "data_train" / "manifest.json").read_text())
    assert data["samples"] == 60 and len(list((results / "nunocs" / "gear" / "data_train").rglob("*.npz"))) > 0
    assert load_model(results / "nunocs" / "gear" / "model.pt").category == "gear"
    (record,) = read_records(wd / TARGET)
    assert record["instance"] == "gear3" and isinstance(record["success"], bool)
    again = subprocess.run([*COMMAND, "-n"], cwd=wd, env=_env(), capture_output=True, text=True, timeout=300)
    assert "Nothing to be done" in again.stdout + again.stderr


def test_the_resumed_run_made_the_smoke_runs_artifacts(wd, tmp_path_factory):
    resumed = wd / "results" / "smoke"
    smoke = tmp_path_factory.getbasetemp() / "smoke0" / "results" / "smoke"
    for run, name in ((resumed, "the resumed run (the test above)"),
                      (smoke, "the smoke run (tests/test_pipeline_smoke.py)")):
        if not (run.parent.parent / TARGET).is_file():
            pytest.skip(f"{name} did not finish in this session: nothing to compare")
    assert not _same_as_the_smoke_run(resumed, smoke)
