"""Cluster readiness in dry runs: the default profile is read, every job sizes itself, the SLURM
profile resolves the DAG (where its plugin is installed: `pip install -e '.[cluster]'`)."""

import importlib.util
import re

import pytest

from tests.test_pipeline_smoke import _snakemake as run_snakemake
from tests.test_pipeline_smoke import copy_workflow


def _snakemake(*args, cwd):
    r = run_snakemake(*args, cwd=cwd, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return r.stdout + r.stderr


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return copy_workflow(tmp_path_factory.mktemp("profiles"))


def _job_resources(out):
    """{rule: [resources line of each job]} from a dry run's job listing (group jobs indented)."""
    jobs, rule = {}, None
    for line in out.splitlines():
        line = line.strip()
        if m := re.fullmatch(r"(?:local)?rule (\w+):", line):
            rule = m.group(1)
        elif line.startswith("resources:") and rule is not None:
            jobs.setdefault(rule, []).append(line)
            rule = None
    return jobs


def test_a_plain_dry_run_reads_the_default_profile(workdir):
    out = _snakemake("-n", "--cores", "2", "--configfile", "conf/pipeline/smoke.yaml", cwd=workdir)
    assert "workflow specific profile profiles/default" in out
    assert "Shell command: yodo assets" in out  # its printshellcmds


def test_every_job_declares_mem_mb_and_runtime_and_only_training_asks_for_a_gpu(workdir):
    rules = set(re.findall(r"^(\w+)$", _snakemake("--list-rules", cwd=workdir), re.M)) - {"all"}
    # The default DAG has a job of every rule (a NUNOCS study retrains, others parse again).
    jobs = _job_resources(_snakemake("-n", "--cores", "2", cwd=workdir))
    assert set(jobs) - {"all"} == rules
    for rule in rules:
        for res in jobs[rule]:
            assert "mem_mb=" in res and "runtime=" in res and "gpu=" not in res, (rule, res)
    training = {"train_nunocs", "study_train_nunocs", "train_kpam", "train_don"}
    jobs = _job_resources(_snakemake("-n", "--cores", "2", "--config", "profile=paper", cwd=workdir))
    assert {rule for rule, lines in jobs.items() if any("gpu=1" in ln for ln in lines)} == training


@pytest.mark.skipif(importlib.util.find_spec("snakemake_executor_plugin_slurm") is None,
                    reason="needs the cluster extra: pip install -e '.[cluster]'")
def test_the_slurm_profile_resolves_the_dag(workdir):
    out = _snakemake("-n", "--profile", "workflow/profiles/slurm", cwd=workdir)
    assert "Using profiles workflow/profiles/slurm and workflow specific profile profiles/default" in out
    assert re.search(r"^total\s+\d+", out, re.M), out[-2000:]
