"""One core for a process whose results must be the same on every run.

Open3D's parallel loops (its ICP among them) sum in an order that depends on how many threads
they run, and they size their pools when the library loads, whatever OMP_NUM_THREADS says:
the same ICP call gave different fits within one process on two cores. Pinned to one core
before Open3D is imported, every call gives the same result. So this module imports neither
Open3D nor anything that does, and callers pin first.
"""

from __future__ import annotations

import contextlib
import os
import sys


def _pinned_counts(cores: list[int]) -> dict[int, int]:
    """How many other processes are pinned to each one of cores alone."""
    counts = dict.fromkeys(cores, 0)
    me = os.getpid()
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                if not f.read(1):  # a kernel thread: per-core by design
                    continue
            mine = os.sched_getaffinity(int(entry.name))
        except OSError:  # gone, or not ours to ask
            continue
        if len(mine) == 1 and (c := next(iter(mine))) in counts:
            counts[c] += 1
    return counts


@contextlib.contextmanager
def _machine_lock():
    """One process at a time on this machine between counting the pinned cores and pinning.
    Two Snakemake jobs that started in the same instant both found no core taken and, by pid
    parity, half the time took the same one: the smoke DAG ran at half speed."""
    import fcntl
    import tempfile

    with open(os.path.join(tempfile.gettempdir(), "yodo-pin-one-core.lock"), "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def pin_one_core(k: int | None = None) -> None:
    """Run this process on one core: the k-th of those it may use (default: the one with the
    fewest processes pinned to it, ties by pid). Choosing by pid alone put two Snakemake jobs
    with pids of one parity on one core while the other idled, at half speed each."""
    if "open3d" in sys.modules:
        import warnings

        warnings.warn("pin_one_core() after Open3D was imported: its thread pools keep their size",
                      stacklevel=2)
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        if k is None:
            with _machine_lock():  # jobs started together would count the same cores free
                counts = _pinned_counts(cores)
                low = min(counts.values())
                free = [c for c in cores if counts[c] == low]
                os.sched_setaffinity(0, {free[os.getpid() % len(free)]})
        else:
            os.sched_setaffinity(0, {cores[k % len(cores)]})
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(1)
