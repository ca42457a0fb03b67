"""Under a storage provider (the Kubernetes profile: S3) a job sees its declared inputs, outputs,
logs and benchmarks as local copies (.snakemake/storage/s3/<bucket>/...), so every folder a rule
passes to its stage has to come from those, never from the RESULTS string in params.

Checked without S3 or a network: the workflow used as a module with a `prefix`, which moves every
declared input, output, log and benchmark just as a storage provider does and leaves params alone
(a dry run against a mock S3 flags the same rules and parameters). Every path in every job's shell
command must then be under the prefix, but for the tracked file that rule tables reads in place
(local(), as on Kubernetes)."""

import re

from tests.test_pipeline_smoke import _snakemake
from tests.test_pipeline_smoke import copy_workflow

PREFIX = "mapped"
IN_PLACE = {"data/paper_tables.json"}

WRAPPER = f"""\
module yodo:
    snakefile: "Snakefile"
    config: config
    prefix: "{PREFIX}"


use rule * from yodo
"""


def _paths(command):
    """The path-like values of a shell command (`key=path`, `key=[a,b]`, `> log`)."""
    for token in command.split():
        value = token.split("=", 1)[-1].strip("'[]\"")
        for part in value.split(","):
            if "/" in part:
                yield part


def unmapped_paths(workdir):
    """{(rule, path)} of a prefixed dry run's shell commands that are not under the prefix, and
    the rules that ran a command."""
    (workdir / "Prefixed.smk").write_text(WRAPPER)
    r = _snakemake("-s", "Prefixed.smk", "-n", "-p", "--forceall", "--cores", "2",
                   "--configfile", "conf/pipeline/default.yaml", cwd=workdir, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    bad, rules, rule = set(), set(), None
    for line in (r.stdout + r.stderr).splitlines():
        if m := re.fullmatch(r"\s*(?:local)?rule (\w+):", line):
            rule = m.group(1)
        elif line.strip().startswith("Shell command: yodo "):
            rules.add(rule)
            bad |= {(rule, p) for p in _paths(line) if not p.startswith(f"{PREFIX}/") and p not in IN_PLACE}
    return bad, rules


def test_every_stage_folder_comes_from_the_jobs_inputs_and_outputs(tmp_path):
    workdir = copy_workflow(tmp_path)
    bad, rules = unmapped_paths(workdir)
    # The default DAG has a job of every rule but all (tests/test_cluster_profiles.py).
    r = _snakemake("--list-rules", cwd=workdir, timeout=300)
    assert rules == set(re.findall(r"^(\w+)$", r.stdout, re.M)) - {"all"}
    assert not bad, sorted(bad)
