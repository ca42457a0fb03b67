"""The studies beside Tables I-III (config studies, ``yodo tables``, in ``results/paper/``): each
is the trials' grid again with one change, compared with the study "paper" (the grid of
Tables I-III, the defaults) on the same method, setting and instances.

- ``ablations.{md,csv,tex,html}``: per ablation and setting, the success with its 95 % Wilson
  interval, the default's, and the difference in percentage points;
- ``disturbance.{md,csv,tex,html}``: the same for the disturbance study (Fig. 5e: Ours and
  Ours-no-tracking with a push during CatBC; the figure is ``figures.disturbance``);
- ``strategies.csv``: Fig. 5(b)'s data, success at each demo strategy per test gear (the
  figure itself is ``figures.strategies``).

A record without a ``study`` field is the paper's (records written before studies existed).
"""

from __future__ import annotations

import pandas as pd

from yodo.report.paper_tables import NAMES, html, latex, markdown, wilson

SETTING = ["method", "task", "tolerance_mm", "layout"]


def with_study(df: pd.DataFrame) -> pd.DataFrame:
    df = df.copy()
    for col, default in (("study", "paper"), ("study_kind", "paper")):
        df[col] = df[col].fillna(default) if col in df else default
    if "study_changes" not in df:
        df["study_changes"] = [[] for _ in range(len(df))]
    df["tol_key"] = df.tolerance_mm.fillna(-1.0)
    return df


def paper_study(df: pd.DataFrame) -> pd.DataFrame:
    """The records of Tables I-III and the Fig. 5(c, d) panels."""
    return df[with_study(df).study.to_numpy() == "paper"]


def rate_row(k: int, n: int) -> dict:
    """k successes of n trials: the rate and its 95 % Wilson interval, in %."""
    lo, hi = wilson(k, n)
    return dict(successes=k, trials=n, success_pct=100.0 * k / n, ci_low_pct=100.0 * lo,
                ci_high_pct=100.0 * hi)


def comparison_rows(df: pd.DataFrame, kind: str = "ablation") -> list[dict]:
    """Per study of ``kind`` (ablation, disturbance) and setting: its success and the default's
    on the same method and instances."""
    df = with_study(df)
    base = df[df.study == "paper"]
    out = []
    abl = df[df.study_kind == kind]
    for (method, task, tol, lay), sub in abl.groupby(["method", "task", "tol_key", "layout"], sort=False):
        ref = base[(base.method == method) & (base.task == task) & (base.tol_key == tol) & (base.layout == lay)
                   & base.instance.isin(set(sub.instance))]
        common = dict(task=task, tolerance_mm=None if tol < 0 else float(tol), layout=lay, method=method)
        default = rate_row(int(ref.success.sum()), len(ref)) if len(ref) else None
        if default is not None:
            out.append(dict(common, study="default", change="-", **default, default_pct=default["success_pct"],
                            diff_pct=0.0))
        for name, s in sub.groupby("study", sort=False):
            r = rate_row(int(s.success.sum()), len(s))
            out.append(dict(common, study=name, change="; ".join(s.study_changes.iloc[0]) or "-", **r,
                            default_pct=None if default is None else default["success_pct"],
                            diff_pct=None if default is None else r["success_pct"] - default["success_pct"]))
    return out


def ablation_frame(rows: list[dict]) -> pd.DataFrame:
    def pct(v) -> str:
        return "-" if v is None else f"{v:+.1f}"

    lines = []
    for r in rows:
        setting = r["task"].replace("_", " ") + ("" if r["tolerance_mm"] is None else f" {r['tolerance_mm']:g} mm")
        lines.append({"setting": setting + ("" if r["layout"] == "open" else f" ({r['layout']})"),
                      "method": NAMES.get(r["method"], r["method"]), "study": r["study"], "change": r["change"],
                      "success": f"{r['successes']}/{r['trials']}",
                      "rate (%) [95 % CI]": f"{r['success_pct']:.1f} [{r['ci_low_pct']:.1f}, {r['ci_high_pct']:.1f}]",
                      "vs default (points)": "-" if r["study"] == "default" else pct(r["diff_pct"])})
    return pd.DataFrame(lines, columns=["setting", "method", "study", "change", "success",
                                        "rate (%) [95 % CI]", "vs default (points)"])


def strategy_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Fig. 5(b)'s data: Ours at 0.5 mm, per demo strategy (the paper study's demo and every
    strategy study's) and test gear, then all gears together."""
    df = with_study(df)
    sel = df[(df.method == "ours") & (df.task == "gear_insertion") & (df.tol_key == 0.5) & (df.layout == "open")
             & df.study_kind.isin(["paper", "strategy"])]
    if sel.empty or "demo_strategy" not in sel:
        return pd.DataFrame(columns=["strategy", "instance", "successes", "trials", "success_pct",
                                     "ci_low_pct", "ci_high_pct"])
    lines = []
    for strategy, s in sel.groupby("demo_strategy", sort=False):
        for inst, g in [*s.groupby("instance"), ("all", s)]:
            lines.append(dict(strategy=strategy, instance=inst, **rate_row(int(g.success.sum()), len(g))))
    return pd.DataFrame(lines)


TITLES = {"ablation": ("ablations", "Ablations: success with one change each"),
          "disturbance": ("disturbance", "Fig. 5(e): success with a push in the hand during CatBC")}


def write(df: pd.DataFrame, out_dir) -> list[dict]:
    """ablations.* , disturbance.* and strategies.csv; returns the compared rows (summary.json)."""
    from pathlib import Path

    from yodo.io import atomic_write_text

    out = Path(out_dir)
    every = []
    for kind, (name, title) in TITLES.items():
        rows = comparison_rows(df, kind)
        every += [dict(r, kind=kind) for r in rows]
        frame = ablation_frame(rows)
        note = ("Each study is the default (the trials of Tables I-III) with one change, on the same "
                "seeded placements.")
        atomic_write_text(out / f"{name}.csv", pd.DataFrame(rows).to_csv(index=False))
        atomic_write_text(out / f"{name}.md", f"# {title}\n\n{note}\n\n"
                          + (markdown(frame) if len(frame) else f"no {kind} study was run\n"))
        atomic_write_text(out / f"{name}.tex", latex(frame, title))
        atomic_write_text(out / f"{name}.html", html(frame, title, note))
    atomic_write_text(out / "strategies.csv", strategy_frame(df).to_csv(index=False))
    return every
