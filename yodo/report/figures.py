"""The paper's Fig. 5 panels that the trial records alone make (``yodo tables``, beside the
tables in ``results/paper/``), each as PNG and SVG:

- ``fig5a_placements``: Fig. 5(a), where the test objects started relative to the receptacle
  (the paper study's seeded placements, shared by every method), coloured by Ours' outcome,
  with the demo's start;
- ``fig5b_strategies``: Fig. 5(b), Ours at 0.5 mm after each demo strategy (the paper study's
  demo and the strategy studies'), per test gear and overall, with 95 % Wilson intervals;
- ``fig5e_disturbance``: Fig. 5(e), Ours and Ours-no-tracking with a seeded push in the hand
  during CatBC next to the same trials without it, with 95 % Wilson intervals;
- ``fig5c_last_inch``: Fig. 5(c), the last-inch running time (simulated s from the keypose to the
  release, ``last_inch_s``) of every successful trial of each method with records, a box per task;
- ``fig5d_obstacles``: Fig. 5(d), the success of Ours with the unseen wall next to the open
  layout, per task and tolerance where both were run, with 95 % Wilson intervals.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from yodo.report.paper_tables import METHODS, NAMES, TABLES

TASK_TITLES = {task: title for _, task, title in TABLES}


def _save(fig, out: Path, name: str) -> list[Path]:
    """The figure as PNG and SVG, each written to a temporary file and renamed; then closed."""
    import os
    import tempfile

    import matplotlib.pyplot as plt

    paths = []
    for ext in ("png", "svg"):
        path = out / f"{name}.{ext}"
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=f".{ext}")
        os.close(fd)
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format=ext)
        os.replace(tmp, path)
        paths.append(path)
    plt.close(fig)
    return paths


def _setting(task: str, tol) -> str:
    """A setting's label: the task and, where it has one, the tolerance."""
    none = tol is None or pd.isna(tol) or tol < 0
    return TASK_TITLES.get(task, task) + ("" if none else f" {tol:g} mm")


def _bars(ax, xs, rows, width: float, label: str, capsize: int = 3) -> None:
    """Bars of success (%) with their 95 % Wilson intervals (rows of ``studies.rate_row``)."""
    ax.bar(xs, [r["success_pct"] for r in rows], width, label=label, capsize=capsize,
           yerr=[[r["success_pct"] - r["ci_low_pct"] for r in rows],
                 [r["ci_high_pct"] - r["success_pct"] for r in rows]])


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
    return _save(fig, out, "fig5c_last_inch")


def obstacles(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from yodo.report.studies import rate_row

    ours = df[df.method == "ours"]
    settings = []
    for (task, tol), s in ours.groupby([ours.task, ours.tolerance_mm.fillna(-1.0)], sort=False):
        if {"open", "wall"} <= set(s.layout):
            settings.append((_setting(task, tol),
                             {lay: rate_row(int(g.success.sum()), len(g)) for lay, g in s.groupby("layout")}))
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * max(len(settings), 1), 3.4))
    for j, lay in enumerate(("open", "wall")):
        _bars(ax, [i + (j - 0.5) * 0.38 for i in range(len(settings))], [by[lay] for _, by in settings],
              0.36, lay)
    ax.set_xticks(range(len(settings)), [s for s, _ in settings], rotation=20, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.legend(title="layout")
    ax.set_title("Fig. 5(d): Ours with an unseen wall")
    return _save(fig, out, "fig5d_obstacles")


def placements(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt
    import numpy as np

    has = df[df.layout == "open"]
    has = has[has.get("start_placement", pd.Series(dtype=object)).notna()] if "start_placement" in has else has[:0]
    tasks = [t for t in TASK_TITLES if t in set(has.task)]
    fig, axes = plt.subplots(1, max(len(tasks), 1), figsize=(4.0 * max(len(tasks), 1), 4.0), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        sub = has[has.task == task].assign(tol=lambda d: d.tolerance_mm.fillna(-1.0))
        ours = sub[sub.method == "ours"].groupby(["tol", "instance", "trial"]).success.first()
        scenes = sub.drop_duplicates(["tol", "instance", "trial"])
        for r in scenes.itertuples():
            p = r.start_placement
            ok = ours.get((r.tol, r.instance, r.trial))
            colour = "0.6" if ok is None else ("tab:green" if ok else "tab:red")
            ax.plot(100 * p["x_m"], 100 * p["y_m"], "o", ms=3, color=colour)
            if p.get("axis_deg") is not None:
                a = np.radians(p["axis_deg"])
                ax.plot(100 * (p["x_m"] + np.array([0, 0.02 * np.cos(a)])),
                        100 * (p["y_m"] + np.array([0, 0.02 * np.sin(a)])), "-", lw=0.8, color=colour)
        demo = sub.get("demo_start_placement", pd.Series(dtype=object)).dropna()
        if len(demo):
            d = demo.iloc[0]
            ax.plot(100 * d["x_m"], 100 * d["y_m"], "*", ms=14, color="tab:blue", label="demo start")
            ax.legend(loc="best", fontsize=8)
        ax.plot(0, 0, "ks", ms=8)
        ax.annotate("receptacle", (0, 0), textcoords="offset points", xytext=(6, 6), fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x in the receptacle frame (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_title(TASK_TITLES[task] + f" ({len(scenes)} placements)")
    if not tasks:
        axes[0][0].text(0.5, 0.5, "no records with placements", ha="center", va="center")
    fig.suptitle("Fig. 5(a): test placements (green: Ours succeeded, red: failed; grey: not run)", y=1.02)
    return _save(fig, out, "fig5a_placements")


def strategies(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from yodo.report.studies import strategy_frame

    data = strategy_frame(df)
    order = [s for s in ("human_naive", "human_pivot", "teleop_naive") if s in set(data.strategy)]
    gears = sorted({i for i in data.instance if i != "all"}, key=lambda n: (len(n), n)) + ["all"]
    fig, ax = plt.subplots(figsize=(1.5 + 0.9 * len(gears), 3.4))
    width = 0.8 / max(len(order), 1)
    for j, strategy in enumerate(order):
        by = data[data.strategy == strategy].set_index("instance")
        xs = [i + (j - (len(order) - 1) / 2) * width for i, g in enumerate(gears) if g in by.index]
        _bars(ax, xs, [by.loc[g] for g in gears if g in by.index], width * 0.95, strategy.replace("_", " "),
              capsize=2)
    ax.set_xticks(range(len(gears)), gears, rotation=30, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    if order:
        ax.legend(title="demo", fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    else:
        ax.text(0.5, 0.5, "no records of Ours at 0.5 mm", ha="center", va="center", transform=ax.transAxes)
    ax.set_title("Fig. 5(b): gear insertion at 0.5 mm, Ours, per demo strategy")
    return _save(fig, out, "fig5b_strategies")


def disturbance(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from yodo.report.studies import comparison_rows

    rows = comparison_rows(df, "disturbance")
    groups = []
    for r in rows:
        key = _setting(r["task"], r["tolerance_mm"]) + f"\n{NAMES.get(r['method'], r['method'])}"
        if not groups or groups[-1][0] != key:
            groups.append((key, {}))
        groups[-1][1]["pushed" if r["study"] != "default" else "default"] = r
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * max(len(groups), 1), 3.4))
    for j, which in enumerate(("default", "pushed")):
        got = [(i, g[which]) for i, (_, g) in enumerate(groups) if which in g]
        _bars(ax, [i + (j - 0.5) * 0.38 for i, _ in got], [r for _, r in got], 0.36,
              "no push" if which == "default" else "push during CatBC")
    ax.set_xticks(range(len(groups)), [k for k, _ in groups], fontsize=8)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    if groups:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no disturbance study was run", ha="center", va="center", transform=ax.transAxes)
    ax.set_title("Fig. 5(e): a push in the hand during CatBC")
    return _save(fig, out, "fig5e_disturbance")


def write(df: pd.DataFrame, out_dir: str | Path, studies: pd.DataFrame | None = None) -> list[Path]:
    """The panels of the paper study's records ``df``; Fig. 5(b) of every study's (``studies``)."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    every = df if studies is None else studies
    return (placements(df, out) + strategies(every, out) + last_inch(df, out) + obstacles(df, out)
            + disturbance(every, out))
