"""One core for a process whose results must be the same on every run.

Open3D's parallel loops (its ICP among them) sum in an order that depends on how many threads
they run, and they size their pools when the library loads, whatever OMP_NUM_THREADS says:
the same ICP call gave different fits within one process on two cores. Pinned to one core
before Open3D is imported, every call gives the same result. So this module imports neither
Open3D nor anything that does, and callers pin first.
"""

from __future__ import annotations

import os
import sys


def pin_one_core(k: int | None = None) -> None:
    """Run this process on one core: the k-th of those it may use (default: by its pid, so
    that parallel jobs spread over the cores)."""
    if "open3d" in sys.modules:
        import warnings

        warnings.warn("pin_one_core() after Open3D was imported: its thread pools keep their size",
                      stacklevel=2)
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[(os.getpid() if k is None else k) % len(cores)]})
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(1)
