"""The ``tables`` stage: the trial tables from the trial records alone, in the paper's layout
(Tables I-III): per task, a row per (method, tolerance, layout), a column per test instance with
its successes out of its trials, and the total success rate in %; the failure reasons beside.
Markdown for reading, CSV (one row per method, task, setting and instance) for analysis.
Every study's records are here (config studies; the grid of Tables I-III is the study "paper").
Beside them, in ``paper_dir``, the paper's own Tables I-III layout with intervals and the paper's
figures (``yodo.report.paper_tables``), the ablations and Fig. 5(b)'s data
(``yodo.report.studies``), and the Fig. 5 panels (``yodo.report.figures``).
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import MISSING

from yodo.errors import require
from yodo.io import atomic_write_text
from yodo.report.figures import write as write_figures
from yodo.report.paper_tables import write as write_paper_tables
from yodo.report.studies import paper_study, with_study
from yodo.report.studies import write as write_studies
from yodo.trials.runner import read_records

log = logging.getLogger("yodo.tables")
TASK_TITLES = {"battery_standing": "Battery standing", "battery_assembly": "Battery assembly",
               "gear_insertion": "Gear insertion"}


@dataclass
class TablesConfig:
    inputs: list[Any] = field(default_factory=list)  # record files of rule trials
    out_dir: str = MISSING
    paper: str = "data/paper_tables.json"  # the paper's figures, for the comparison columns
    paper_dir: str = "results/paper"  # Tables I-III in the paper's layout


def validate(cfg: TablesConfig) -> None:
    require(len(cfg.inputs) > 0, "inputs", "needs at least one record file of `yodo trials`")


def records_frame(paths) -> pd.DataFrame:
    rows = [r for p in paths for r in read_records(p)]
    df = with_study(pd.DataFrame(rows))
    df["success"] = df["success"].astype(bool)
    df["tolerance"] = df["tolerance_mm"].map(lambda t: "" if pd.isna(t) else f"{t:g} mm")
    return df


def per_instance(df: pd.DataFrame) -> pd.DataFrame:
    keys = ["study", "method", "task", "tolerance", "layout", "instance"]
    g = df.groupby(keys, sort=False)
    return pd.DataFrame(dict(successes=g["success"].sum().astype(int), trials=g["success"].size())
                        ).reset_index()


def markdown(df: pd.DataFrame) -> str:
    counts = per_instance(df)
    out = ["# Trials\n", "Successes per test instance out of its trials; Total: over all of "
           "the setting's trials. From the trial records alone.\n"]
    for task, title in TASK_TITLES.items():
        sub = counts[counts.task == task]
        if sub.empty:
            continue
        instances = sorted(sub.instance.unique(), key=lambda n: (len(n), n))
        head = ["study", "method", "tolerance", "layout", *instances, "Total", "failures"]
        lines = [f"## {title}\n", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for (study, method, tol, lay), s in sub.groupby(["study", "method", "tolerance", "layout"], sort=False):
            cell = {r.instance: f"{r.successes}/{r.trials}" for r in s.itertuples()}
            raw = df[(df.study == study) & (df.task == task) & (df.method == method) & (df.tolerance == tol)
                     & (df.layout == lay)]
            reasons = Counter(raw.loc[~raw.success, "failure_reason"])
            why = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "-"
            total = 100.0 * s.successes.sum() / s.trials.sum()
            lines.append("| " + " | ".join([study, method, tol or "-", lay,
                                            *[cell.get(i, "") for i in instances],
                                            f"{total:.1f} %", why]) + " |")
        out.append("\n".join(lines) + "\n")
    return "\n".join(out)


def run_stage(cfg: TablesConfig) -> None:
    df = records_frame(cfg.inputs)
    out = Path(cfg.out_dir)
    atomic_write_text(out / "trials.csv", per_instance(df).to_csv(index=False))
    atomic_write_text(out / "trials.md", markdown(df))
    paper = paper_study(df)
    write_paper_tables(paper, cfg.paper, cfg.paper_dir, studies=write_studies(df, cfg.paper_dir), every=df)
    write_figures(paper, cfg.paper_dir, studies=df)
    log.info("%d trials from %d record files -> %s, %s", len(df), len(cfg.inputs), out, cfg.paper_dir)
    print(markdown(df))
