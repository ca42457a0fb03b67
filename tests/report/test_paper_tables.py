import json
import math

import pandas as pd
import pytest

from yodo.errors import ArtifactError
from yodo.report import paper_tables as pt

PAPER = "data/paper_tables.json"


def _records():
    rows = []

    def add(method, task, instance, outcomes, tol=None, layout="open", reason="dropped"):
        for k, ok in enumerate(outcomes):
            rows.append(dict(method=method, task=task, instance=instance, tolerance_mm=tol, layout=layout,
                             trial=k, success=bool(ok), failure_reason=None if ok else reason))

    add("ours", "battery_standing", "battery1", [1, 1, 1, 1, 0])
    add("ours", "battery_standing", "battery2", [1, 1, 1, 1, 1])
    add("kpam", "battery_standing", "battery1", [0, 0, 1, 0, 0], reason="reversed")
    add("kpam", "battery_standing", "battery2", [1, 0, 1, 0, 1])
    add("ours", "battery_standing", "battery1", [0, 0, 0, 0, 0], layout="wall")  # not Table I
    add("ours", "gear_insertion", "gear1", [1, 1, 0, 0, 0], tol=0.5)
    add("ours", "gear_insertion", "gear1", [1, 1, 1, 1, 1], tol=5.0)
    return pd.DataFrame(rows)


def test_wilson_matches_the_textbook_interval():
    lo, hi = pt.wilson(9, 10)
    assert abs(lo - 0.5958) < 1e-3 and abs(hi - 0.9821) < 1e-3
    assert pt.wilson(0, 5)[0] == 0.0 and pt.wilson(5, 5)[1] == 1.0
    assert all(math.isnan(v) for v in pt.wilson(0, 0))


def test_hand_made_records_give_the_expected_cells_totals_and_intervals(tmp_path):
    summary = pt.write(_records(), PAPER, tmp_path)
    row = {(r["table"], r["method"], r["tolerance_mm"]): r for r in summary}
    ours = row[("I", "ours", None)]
    assert (ours["successes"], ours["trials"]) == (9, 10)  # the wall trials stay out
    assert (round(ours["ci_low"], 3), round(ours["ci_high"], 3)) == (0.596, 0.982)
    assert ours["paper_rate"] == 1.0
    assert (row[("I", "kpam", None)]["successes"], row[("I", "kpam", None)]["paper_rate"]) == (4, 0.511)
    t1 = pd.read_csv(tmp_path / "table_I.csv")
    cells = t1.set_index("instance")
    assert cells.loc["battery1", "Ours"] == "4/5" and cells.loc["battery2", "KPAM"] == "3/5"
    total = cells.loc["Total (%) [95 % CI] (paper)"]
    assert total["Ours"] == "90.0 [59.6, 98.2] (100.0)"
    assert total["KPAM"].startswith("40.0 [") and total["KPAM"].endswith("(51.1)")
    # Table III: a row per gear and tolerance, a total per tolerance.
    t3 = pd.read_csv(tmp_path / "table_III.csv", dtype=str)
    assert list(t3.columns[:2]) == ["instance", "tolerance_mm"]
    assert t3[(t3.instance == "gear1") & (t3.tolerance_mm == "0.5")]["Ours"].item() == "2/5"
    totals = t3[t3.instance.str.startswith("Total")].set_index("tolerance_mm")
    assert totals.loc["5", "Ours"] == "100.0 [56.6, 100.0] (100.0)"
    assert "\\toprule" in (tmp_path / "table_III.tex").read_text()
    fails = pd.read_csv(tmp_path / "failures.csv").set_index(["task", "method"])
    assert tuple(fails.loc[("battery_standing", "KPAM"), ["reversed", "dropped"]]) == (4, 2)
    assert len(json.loads((tmp_path / "summary.json").read_text())["rows"]) == len(summary)


def test_trials_that_raised_count_as_failures_and_are_listed_with_their_message(tmp_path):
    df = _records()
    df.loc[df.index[4], ["failure_reason"]] = "error"  # ours, battery1, trial 4
    df["failure_detail"] = df.failure_reason.map(lambda r: "InjectedFault: at step 7" if r == "error" else "")
    summary = pt.write(df, PAPER, tmp_path)
    ours = {(r["table"], r["method"], r["tolerance_mm"]): r for r in summary}[("I", "ours", None)]
    assert (ours["successes"], ours["trials"]) == (9, 10)
    fails = pd.read_csv(tmp_path / "failures.csv").set_index(["task", "method"])
    assert fails.loc[("battery_standing", "Ours"), "error"] == 1
    md = (tmp_path / "tables.md").read_text().split('## Trials that raised (failure reason "error")')[1]
    assert "| battery_standing | Ours | - | open | battery1 | 4 | InjectedFault: at step 7 |" in md  # no study column
    assert "InjectedFault: at step 7" in (tmp_path / "failures.html").read_text()


def test_a_method_without_records_reads_not_run_never_zero(tmp_path):
    pt.write(_records(), PAPER, tmp_path)
    t1 = pd.read_csv(tmp_path / "table_I.csv").set_index("instance")
    assert (t1["DON"] == "not run").all() and (t1["KPAM 2.0 BC"] == "not run").all()
    t2 = pd.read_csv(tmp_path / "table_II.csv")
    assert (t2.drop(columns="instance") == "not run").all().all()


def test_missing_paper_figures_get_one_clear_error(tmp_path):
    with pytest.raises(ArtifactError, match="paper figures"):
        pt.write(_records(), tmp_path / "none.json", tmp_path)


def test_the_figures_come_from_the_records_even_without_a_wall_layout(tmp_path):
    from yodo.report.figures import write as write_figures

    df = _records()
    df["last_inch_s"] = 5.0
    paths = write_figures(df, tmp_path)
    assert sorted(p.name for p in paths) == [f"{f}.{e}" for f in ("fig5a_placements", "fig5b_strategies",
                                                                 "fig5c_last_inch", "fig5d_obstacles",
                                                                 "fig5e_disturbance")
                                             for e in ("png", "svg")]
    assert all(p.stat().st_size > 1000 for p in paths)
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
    write_figures(df[df.layout == "open"], tmp_path)  # no wall trials: an empty panel, no error
