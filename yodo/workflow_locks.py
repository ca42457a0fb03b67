"""Stale Snakemake locks: a run killed with ``kill -9`` (or a power loss) leaves its locks in
``.snakemake/locks``, and the next ``snakemake`` stops with a ``LockException`` until someone
runs ``--unlock``. The Snakefile calls ``remove_stale`` in the main process: when no live
Snakemake process has this working directory, the locks are a dead run's and go, with one line
saying so. A live run's locks stay, so two runs on one directory still exclude each other.

Only this machine's processes are seen: a run's main process is local even when its jobs go to
a cluster, and cluster jobs (not main processes) never call this.
"""

from __future__ import annotations

import os
from pathlib import Path


def _ancestors() -> set[int]:
    pids, pid = set(), os.getpid()
    while pid > 1:
        pids.add(pid)
        try:
            with open(f"/proc/{pid}/stat") as f:
                pid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return pids


def live_runs(workdir: str | Path) -> list[int]:
    """Pids of the other Snakemake processes whose working directory is workdir."""
    workdir = os.path.realpath(workdir)
    mine = _ancestors()
    found = []
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit() or int(entry.name) in mine:
            continue
        try:
            with open(f"/proc/{entry.name}/cmdline", "rb") as f:
                cmd = f.read()
            if b"snakemake" in cmd and os.path.realpath(f"/proc/{entry.name}/cwd") == workdir:
                found.append(int(entry.name))
        except OSError:  # gone, or not ours to look at
            continue
    return found


def remove_stale(workdir: str | Path = ".") -> bool:
    """Remove workdir's Snakemake locks if no live run holds them; whether any were removed."""
    locks = Path(workdir) / ".snakemake" / "locks"
    if not locks.is_dir() or not any(locks.iterdir()) or live_runs(workdir):
        return False
    for lock in locks.iterdir():
        lock.unlink(missing_ok=True)
    print(f"yodo: removed the locks of a Snakemake run that was killed ({locks}); "
          "its unfinished outputs are remade", flush=True)
    return True
