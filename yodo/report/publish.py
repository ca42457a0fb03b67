"""Publish a finished run's ``results/paper/`` in the README: the totals of Tables I-III next to
the paper's figures, with the commit and the config that produced them, between the README's
``<!-- results:begin -->`` and ``<!-- results:end -->`` markers (``make publish``). The
numbers come from ``summary.json`` alone; ``results/paper/`` itself is tracked in git.

    python -m yodo.report.publish results/paper --config conf/pipeline/default.yaml
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from yodo.errors import ArtifactError, YodoError
from yodo.io import atomic_write_text
from yodo.report.paper_tables import NAMES, TABLES

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def totals_markdown(summary: dict) -> str:
    """One table per paper table: a row per method (and tolerance), the reproduction's rate with
    its interval and n/k, and the paper's figure."""
    out = []
    for number, task, title in TABLES:
        rows = [r for r in summary["rows"] if r["table"] == number]
        if not rows:
            continue
        lines = [f"**Table {number}: {title}**\n", "| method | tolerance | reproduced (%) [95 % CI] | n/k | paper (%) |",
                 "|---|---|---|---|---|"]
        for r in rows:
            got = ("not run" if not r["trials"] else
                   f"{_pct(r['rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}]")
            tol = "-" if r["tolerance_mm"] is None else f"{r['tolerance_mm']:g} mm"
            lines.append(f"| {NAMES.get(r['method'], r['method'])} | {tol} | {got} | "
                         f"{r['successes']}/{r['trials']} | {_pct(r['paper_rate'])} |")
        out.append("\n".join(lines) + "\n")
    return "\n".join(out)


def block(paper_dir: Path, config: str, commit: str) -> str:
    path = paper_dir / "summary.json"
    try:
        summary = json.loads(path.read_text())
        summary["rows"]
    except (OSError, ValueError, KeyError) as e:
        raise ArtifactError(f"missing or corrupt {path}: {e} (produced by rule 'tables')") from None
    runtimes = paper_dir / "runtimes.md"
    note = (f"Produced by `snakemake --cores 2 --configfile {config}` at commit `{commit}`; the whole of "
            f"it is in `{paper_dir}/` (Markdown, CSV, LaTeX, the Fig. 5 panels, `summary.json`)"
            + (f", its running time per rule in `{runtimes}`." if runtimes.is_file() else "."))
    return f"{BEGIN}\n{note}\n\n{totals_markdown(summary)}{END}"


def publish(readme: Path, paper_dir: Path, config: str, commit: str | None = None) -> str:
    if commit is None:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                check=False).stdout.strip() or "unknown"
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        raise YodoError(f"{readme} has no {BEGIN} ... {END} markers to publish between")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + block(paper_dir, config, commit) + tail
    atomic_write_text(readme, new)
    return new


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("paper_dir", type=Path)
    p.add_argument("--config", default="conf/pipeline/default.yaml")
    p.add_argument("--readme", type=Path, default=Path("README.md"))
    args = p.parse_args(argv)
    try:
        publish(args.readme, args.paper_dir, args.config)
    except YodoError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"published {args.paper_dir} in {args.readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
