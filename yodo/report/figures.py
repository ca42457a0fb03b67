"""The paper's Fig. 5 panels that the trial records alone make (``yodo tables``, beside the
tables in ``results/paper/``), each as PNG and SVG:

- ``fig5c_last_inch``: Fig. 5(c), the last-inch running time (simulated s from the keypose to the
  release, ``last_inch_s``) of every successful trial of each method with records, a box per task;
- ``fig5d_obstacles``: Fig. 5(d), the success of Ours with the unseen wall next to the open
  layout, per task and tolerance where both were run, with 95 % Wilson intervals.

Fig. 5(a) (placements) and 5(b) (demo strategies) need records this stage does not have yet.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from yodo.report.paper_tables import METHODS, NAMES, TABLES, wilson

TASK_TITLES = {task: title for _, task, title in TABLES}


def _save(fig, out: Path, name: str) -> list[Path]:
    import os
    import tempfile

    paths = []
    for ext in ("png", "svg"):
        path = out / f"{name}.{ext}"
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=f".{ext}")
        os.close(fd)
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format=ext)
        os.replace(tmp, path)
        paths.append(path)
    return paths


def last_inch(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    ok = df[df.success & (df.layout == "open") & df.get("last_inch_s", pd.Series(dtype=float)).notna()]
    tasks = [t for t in TASK_TITLES if t in set(ok.task)]
    methods = [m for m in METHODS if m in set(ok.method)]
    fig, axes = plt.subplots(1, max(len(tasks), 1), figsize=(4.2 * max(len(tasks), 1), 3.4), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        sub = ok[ok.task == task]
        data = [sub[sub.method == m].last_inch_s.to_numpy() for m in methods]
        keep = [(NAMES[m], d) for m, d in zip(methods, data) if len(d)]
        ax.boxplot([d for _, d in keep], showfliers=True)
        ax.set_xticks(range(1, len(keep) + 1), [n for n, _ in keep], rotation=45, ha="right")
        ax.set_title(TASK_TITLES[task])
        ax.set_ylabel("last inch (simulated s)")
    if not tasks:
        axes[0][0].text(0.5, 0.5, "no successful trial with a last inch", ha="center", va="center")
    fig.suptitle("Fig. 5(c): last-inch running time, successful trials", y=1.04)
    paths = _save(fig, out, "fig5c_last_inch")
    plt.close(fig)
    return paths


def obstacles(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    ours = df[df.method == "ours"]
    settings = []
    for (task, tol), s in ours.groupby([ours.task, ours.tolerance_mm.fillna(-1.0)], sort=False):
        if {"open", "wall"} <= set(s.layout):
            label = TASK_TITLES.get(task, task) + ("" if tol < 0 else f" {tol:g} mm")
            settings.append((label, {lay: (int(g.success.sum()), len(g)) for lay, g in s.groupby("layout")}))
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * max(len(settings), 1), 3.4))
    for j, lay in enumerate(("open", "wall")):
        xs, ys, err = [], [], [[], []]
        for i, (_, by) in enumerate(settings):
            k, n = by[lay]
            lo, hi = wilson(k, n)
            xs.append(i + (j - 0.5) * 0.38)
            ys.append(100 * k / n)
            err[0].append(100 * (k / n - lo))
            err[1].append(100 * (hi - k / n))
        ax.bar(xs, ys, 0.36, yerr=err, capsize=3, label=lay)
    ax.set_xticks(range(len(settings)), [s for s, _ in settings], rotation=20, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.legend(title="layout")
    ax.set_title("Fig. 5(d): Ours with an unseen wall")
    paths = _save(fig, out, "fig5d_obstacles")
    plt.close(fig)
    return paths


def write(df: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return last_inch(df, out) + obstacles(df, out)
