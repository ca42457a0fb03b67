import os
import subprocess
import sys

import pytest

from yodo.cores import _pinned_counts

CORES = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


@pytest.mark.skipif(len(CORES) < 2, reason="needs two cores to choose between")
def test_a_job_pins_itself_to_a_core_that_no_other_job_holds():
    # Another job already holds the first core alone.
    holder = subprocess.Popen(["sleep", "30"], preexec_fn=lambda: os.sched_setaffinity(0, {CORES[0]}))
    try:
        before = _pinned_counts(CORES)
        assert before[CORES[0]] >= 1
        out = subprocess.run([sys.executable, "-c", "import os; from yodo.cores import pin_one_core; "
                              "pin_one_core(); print(sorted(os.sched_getaffinity(0))[0])"],
                             capture_output=True, text=True, check=True)
        chosen = int(out.stdout.strip())
        assert before[chosen] == min(before.values())
    finally:
        holder.kill()
