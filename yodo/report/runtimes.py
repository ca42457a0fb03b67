"""The ``runtimes`` stage: the per-rule running time of a pipeline run, from the ``benchmark:``
files Snakemake writes beside every job (``results/benchmarks/<rule>/<job>.tsv``), as
``runtimes.{csv,md,html}`` in ``results/paper/`` (the report's runtime table). Wall seconds are the
job's own; the DAG's wall time is less than their sum where jobs ran side by side.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from omegaconf import MISSING

from yodo.errors import ArtifactError, require
from yodo.io import atomic_write_text
from yodo.report.paper_tables import html, markdown

log = logging.getLogger("yodo.runtimes")


@dataclass
class RuntimesConfig:
    benchmarks_dir: str = MISSING  # results/benchmarks: <rule>/<job>.tsv
    out_dir: str = MISSING


def validate(cfg: RuntimesConfig) -> None:
    require(Path(cfg.benchmarks_dir).is_dir(), "benchmarks_dir",
            f"{cfg.benchmarks_dir} is not a directory (the pipeline's benchmark: files)")


def jobs(benchmarks_dir: str | Path) -> pd.DataFrame:
    """One row per job: its rule, wall and CPU seconds and peak memory."""
    root = Path(benchmarks_dir)
    rows = []
    for path in sorted(root.rglob("*.tsv")):
        try:
            b = pd.read_csv(path, sep="\t")
            wall, cpu, rss = float(b["s"].iloc[-1]), float(b["cpu_time"].iloc[-1]), b["max_rss"].iloc[-1]
        except (OSError, ValueError, KeyError, IndexError, pd.errors.ParserError) as e:
            raise ArtifactError(f"corrupt benchmark file {path}: {e} (rerun its rule)") from None
        rows.append(dict(rule=path.relative_to(root).parts[0], job=str(path.relative_to(root).with_suffix("")),
                         wall_s=wall, cpu_s=cpu, max_rss_mb=pd.to_numeric(rss, errors="coerce")))
    return pd.DataFrame(rows, columns=["rule", "job", "wall_s", "cpu_s", "max_rss_mb"])


def per_rule(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby("rule", sort=False)
    out = pd.DataFrame(dict(jobs=g.size(), wall_s_total=g.wall_s.sum(), wall_s_median=g.wall_s.median(),
                            wall_s_max=g.wall_s.max(), cpu_s_total=g.cpu_s.sum(),
                            max_rss_mb=g.max_rss_mb.max())).reset_index()
    out = out.sort_values("wall_s_total", ascending=False, ignore_index=True)
    total = dict(rule="all jobs", jobs=int(out.jobs.sum()), wall_s_total=out.wall_s_total.sum(),
                 wall_s_median=df.wall_s.median(), wall_s_max=df.wall_s.max(), cpu_s_total=out.cpu_s_total.sum(),
                 max_rss_mb=df.max_rss_mb.max())
    return pd.concat([out, pd.DataFrame([total])], ignore_index=True).round(1)


def run_stage(cfg: RuntimesConfig) -> None:
    table = per_rule(jobs(cfg.benchmarks_dir))
    out = Path(cfg.out_dir)
    atomic_write_text(out / "runtimes.csv", table.to_csv(index=False))
    atomic_write_text(out / "runtimes.html", html(table, "Running time per rule", "Seconds of each job "
                                                  "alone, from its benchmark: file; jobs ran side by side."))
    atomic_write_text(out / "runtimes.md", "# Running time per rule\n\nFrom the rules' benchmark: files "
                      "(seconds of each job alone; jobs ran side by side on the cores).\n\n" + markdown(table))
    log.info("%d jobs of %d rules, %.0f s of job wall time -> %s", int(table.jobs.iloc[-1]), len(table) - 1,
             table.wall_s_total.iloc[-1], out)
    print(markdown(table))
