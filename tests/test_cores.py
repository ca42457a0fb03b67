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


# Pins itself at a shared start instant, says where, and stays pinned a while.
RACER = ("import os, sys, time; from yodo.cores import pin_one_core; "
         "t = float(sys.argv[1]); time.sleep(max(0.0, t - time.time())); pin_one_core(); "
         "print(sorted(os.sched_getaffinity(0))[0], flush=True); time.sleep(2)")


@pytest.mark.skipif(len(CORES) != 2, reason="the race is between two jobs on two cores")
def test_two_jobs_starting_together_take_the_two_cores():
    from yodo.cores import _pinned_counts

    if any(_pinned_counts(CORES).values()):
        pytest.skip("other processes hold cores here; the counts would decide, not the race")
    import time

    start = str(time.time() + 1.5)  # both past their imports by then
    racers = [subprocess.Popen([sys.executable, "-c", RACER, start], stdout=subprocess.PIPE, text=True)]
    while True:  # until the next pid has the first's parity, as two jobs' pids often have
        spacer = subprocess.Popen(["true"])
        spacer.wait()
        if spacer.pid % 2 != racers[0].pid % 2:
            break
    racers.append(subprocess.Popen([sys.executable, "-c", RACER, start], stdout=subprocess.PIPE, text=True))
    cores = [int(p.communicate(timeout=60)[0].strip()) for p in racers]
    assert sorted(cores) == CORES


@pytest.mark.skipif(len(CORES) < 2, reason="needs two cores to lose one")
def test_a_benchmark_run_in_process_pins_the_test_process():
    from yodo.cores import pin_one_core

    pin_one_core(0)  # what yodo.bench.trials, demo and tracker_cell do when a test calls them
    assert len(os.sched_getaffinity(0)) == 1


@pytest.mark.skipif(len(CORES) < 2, reason="needs two cores to lose one")
def test_the_next_test_has_its_cores_back():
    """tests/conftest.py's _keep_all_cores: else the smoke DAG runs on one core."""
    assert sorted(os.sched_getaffinity(0)) == CORES
