import json
import os
import subprocess
import sys

import pytest

CORES = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []

# The child reports what it saw and what it chose: other jobs on this machine may come and go.
CHILD = ("import json, os; from yodo.cores import _pinned_counts, pin_one_core; "
         "c = _pinned_counts(sorted(os.sched_getaffinity(0))); pin_one_core(); "
         "print(json.dumps([c, sorted(os.sched_getaffinity(0))]))")


@pytest.mark.skipif(len(CORES) < 2, reason="needs two cores to choose between")
def test_a_job_pins_itself_to_a_core_that_the_fewest_jobs_hold():
    # Another job holds the first core alone.
    holder = subprocess.Popen(["sleep", "30"], preexec_fn=lambda: os.sched_setaffinity(0, {CORES[0]}))
    try:
        out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True)
    finally:
        holder.kill()
    counts, chosen = json.loads(out.stdout.strip().splitlines()[-1])
    counts = {int(k): v for k, v in counts.items()}
    assert counts[CORES[0]] >= 1  # the holder is counted
    assert len(chosen) == 1 and counts[chosen[0]] == min(counts.values())
