"""The paper's Tables I-III from the trial records (``yodo tables``, written to ``results/paper/``):
one row per test instance (Table III: per instance and tolerance), one column per method in the
paper's order, n/k per cell and a total row in %, each total with its 95 % Wilson interval and
the paper's own figure beside it (``data/paper_tables.json``, parsed from the paper's LaTeX: the
only numbers here that are not the records'). A method with no records reads "not run", never 0.

Only the open layout enters Tables I-III; the wall layout is the paper's Fig. 5(d). Formats:
Markdown, CSV and LaTeX (booktabs), a failure-reason table per task and method, and
``summary.json`` with one row per (table, method, tolerance, layout).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from yodo.errors import ArtifactError

METHODS = ("kpam", "kpam_bc", "kpam2", "kpam2_bc", "don", "don_bc", "ours_no_tracking", "ours")
NAMES = {"kpam": "KPAM", "kpam_bc": "KPAM BC", "kpam2": "KPAM 2.0", "kpam2_bc": "KPAM 2.0 BC",
         "don": "DON", "don_bc": "DON BC", "ours_no_tracking": "Ours-no-tracking", "ours": "Ours"}
TABLES = (("I", "battery_standing", "Battery standing"), ("II", "battery_assembly", "Battery assembly"),
          ("III", "gear_insertion", "Gear insertion"))
NOT_RUN = "not run"


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials, as fractions."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def load_paper(path: str | Path) -> dict:
    path = Path(path)
    try:
        d = json.loads(path.read_text())
        d["tables"]["battery_standing"]["total_pct"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ArtifactError(f"missing or malformed paper figures {path}: {e} (it ships with the repo: "
                            f"git checkout {path})") from e
    return d


def _tol_key(t) -> str:
    return "" if t is None or (isinstance(t, float) and math.isnan(t)) else f"{float(t):g}"


def rows(df: pd.DataFrame, paper: dict) -> list[dict]:
    """summary.json's rows: per table, method and tolerance (open layout), the records' total."""
    out = []
    open_ = df[df.layout == "open"]
    for number, task, _ in TABLES:
        sub = open_[open_.task == task]
        tols = sorted({_tol_key(t) for t in sub.tolerance_mm}, key=lambda s: float(s) if s else -1) or [""]
        ptot = paper["tables"][task]["total_pct"]
        for tol in tols:
            for m in METHODS:
                sel = sub[(sub.method == m) & (sub.tolerance_mm.map(_tol_key) == tol)]
                k, n = int(sel.success.sum()), int(len(sel))
                lo, hi = wilson(k, n)
                pr = (ptot.get(tol, {}) if tol else ptot).get(m)
                out.append(dict(table=number, task=task, method=m, tolerance_mm=float(tol) if tol else None,
                                layout="open", successes=k, trials=n, rate=k / n if n else None,
                                ci_low=None if n == 0 else lo, ci_high=None if n == 0 else hi,
                                paper_rate=None if pr is None else pr / 100.0))
    return out


def _grid(df: pd.DataFrame, task: str) -> tuple[list[tuple[str, str]], dict]:
    sub = df[(df.task == task) & (df.layout == "open")]
    cells = {}
    for (inst, tol, m), s in sub.groupby([sub.instance, sub.tolerance_mm.map(_tol_key), sub.method]):
        cells[(inst, tol, m)] = f"{int(s.success.sum())}/{len(s)}"
    keys = sorted({(i, t) for i, t, _ in cells}, key=lambda k: (len(k[0]), k[0], float(k[1]) if k[1] else -1))
    return keys, cells


def _total(r: dict) -> str:
    if r["trials"] == 0:
        return NOT_RUN
    paper = "-" if r["paper_rate"] is None else f"{100 * r['paper_rate']:.1f}"
    return f"{100 * r['rate']:.1f} [{100 * r['ci_low']:.1f}, {100 * r['ci_high']:.1f}] ({paper})"


def table_frame(df: pd.DataFrame, summary: list[dict], number: str, task: str) -> pd.DataFrame:
    """One table: a row per instance (and tolerance), a column per method, then the totals."""
    keys, cells = _grid(df, task)
    ran = {r["method"] for r in summary if r["table"] == number and r["trials"]}
    lines = []
    for inst, tol in keys:
        row = {"instance": inst, "tolerance_mm": tol or "-"}
        row.update({NAMES[m]: cells.get((inst, tol, m), "") if m in ran else NOT_RUN for m in METHODS})
        lines.append(row)
    for tol in sorted({r["tolerance_mm"] for r in summary if r["table"] == number},
                      key=lambda t: -1 if t is None else t):
        row = {"instance": "Total (%) [95 % CI] (paper)", "tolerance_mm": "-" if tol is None else f"{tol:g}"}
        row.update({NAMES[r["method"]]: _total(r) for r in summary
                    if r["table"] == number and r["tolerance_mm"] == tol})
        lines.append(row)
    frame = pd.DataFrame(lines)
    if task != "gear_insertion":
        frame = frame.drop(columns="tolerance_mm")
    return frame


def failures_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Per task and method (open layout), the count of each failure reason."""
    open_ = df[(df.layout == "open") & ~df.success]
    if open_.empty:
        return pd.DataFrame()
    counts = pd.crosstab([open_.task, open_.method.map(lambda m: NAMES.get(m, m))], open_.failure_reason)
    return counts.rename_axis(index=["task", "method"], columns=None).reset_index()


def errors_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Every trial that raised (reason "error": PhysX, a NaN, a bug, an injected fault), with its message."""
    if "failure_reason" not in df:
        return pd.DataFrame()
    err = df[df.failure_reason == "error"].copy()
    err["method"] = err.method.map(lambda m: NAMES.get(m, m))
    err["tolerance_mm"] = err.tolerance_mm.map(lambda t: "-" if pd.isna(t) else f"{t:g}")
    cols = ["study", "task", "method", "tolerance_mm", "layout", "instance", "trial", "seed", "failure_detail"]
    return err[[c for c in cols if c in err]].reset_index(drop=True)


def markdown(frame: pd.DataFrame) -> str:
    cols = list(frame.columns)
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(str(v) for v in r) + " |" for r in frame.itertuples(index=False)]
    return "\n".join(out) + "\n"


def latex(frame: pd.DataFrame, caption: str) -> str:
    def esc(v) -> str:
        return str(v).replace("%", r"\%").replace("_", r"\_")

    cols = list(frame.columns)
    body = [" & ".join(esc(v) for v in r) + r" \\" for r in frame.itertuples(index=False)]
    n_total = sum(1 for v in frame.iloc[:, 0] if str(v).startswith("Total"))
    if n_total:
        body.insert(len(body) - n_total, r"\midrule")
    return "\n".join([r"\begin{table}[t]", r"\centering", rf"\caption{{{esc(caption)}}}",
                      r"\resizebox{\linewidth}{!}{%", rf"\begin{{tabular}}{{{'l' * len(cols)}}}", r"\toprule",
                      " & ".join(esc(c) for c in cols) + r" \\", r"\midrule", *body, r"\bottomrule",
                      r"\end{tabular}}", r"\end{table}"]) + "\n"


def html(frame: pd.DataFrame, title: str, note: str = "", more: tuple = ()) -> str:
    """A table as a standalone HTML page (what the HTML report shows inline); ``more``: further
    (title, frame) sections of the page."""
    import html as escape

    style = ("body{font-family:sans-serif;font-size:13px;margin:12px}table{border-collapse:collapse}"
             "th,td{border-bottom:1px solid #ccc;padding:3px 8px;text-align:left}th{background:#eee}"
             "tr:hover td{background:#f6f6f6}p{max-width:60em;color:#444}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape.escape(title)}</title>"
            f"<style>{style}</style></head><body><h3>{escape.escape(title)}</h3>"
            + (f"<p>{escape.escape(note)}</p>" if note else "")
            + frame.to_html(index=False, border=0, na_rep="")
            + "".join(f"<h3>{escape.escape(t)}</h3>" + f.to_html(index=False, border=0, na_rep="")
                      for t, f in more if not f.empty)
            + "</body></html>\n")


def write(df: pd.DataFrame, paper_path: str | Path, out_dir: str | Path, studies: list[dict] = (),
          every: pd.DataFrame | None = None) -> list[dict]:
    """The tables of the paper study's records; ``studies``: the studies' compared rows, for
    summary.json; ``every``: all studies' records, whose trials that raised are listed."""
    from yodo.io import atomic_write_json, atomic_write_text

    paper = load_paper(paper_path)
    summary = rows(df, paper)
    out = Path(out_dir)
    md = ["# Tables I-III, reproduced\n",
          "Successes out of trials per test instance and method (open layout); totals in % with "
          "the 95 % Wilson interval and, in parentheses, the paper's figure "
          f"({paper.get('source', 'the paper')}). \"{NOT_RUN}\": the method has no records.\n"]
    for number, task, title in TABLES:
        frame = table_frame(df, summary, number, task)
        atomic_write_text(out / f"table_{number}.csv", frame.to_csv(index=False))
        atomic_write_text(out / f"table_{number}.tex", latex(frame, f"Table {number}: {title}"))
        atomic_write_text(out / f"table_{number}.html", html(frame, f"Table {number}: {title}", md[1].strip()))
        md.append(f"## Table {number}: {title}\n\n" + markdown(frame))
    fails = failures_frame(df)
    md.append("## Failure reasons (open layout)\n\n" + (markdown(fails) if not fails.empty else "none\n"))
    errors = errors_frame(df if every is None else every)
    md.append("## Trials that raised (failure reason \"error\")\n\n"
              + (markdown(errors) if not errors.empty else "none\n"))
    atomic_write_text(out / "failures.csv", fails.to_csv(index=False))
    atomic_write_text(out / "failures.html", html(
        fails, "Failure reasons (open layout)", "Per task and method, the count of each recorded "
        "reason; \"error\": the trial raised, each one listed below with its message.",
        more=(("Trials that raised", errors),)))
    atomic_write_text(out / "tables.md", "\n".join(md))
    atomic_write_json(out / "summary.json", {"source": str(paper_path), "rows": summary,
                                             "studies": list(studies)})
    return summary
