import pandas as pd

from yodo.report import studies
from yodo.report.figures import write as write_figures


def _records():
    rows = []

    def add(study, kind, task, instance, outcomes, tol=None, changes=(), strategy="human_naive"):
        for k, ok in enumerate(outcomes):
            rows.append(dict(study=study, study_kind=kind, study_changes=list(changes), method="ours",
                             task=task, instance=instance, tolerance_mm=tol, layout="open", trial=k,
                             success=bool(ok), failure_reason=None if ok else "stuck_on_top",
                             demo_strategy=strategy,
                             start_placement=dict(x_m=0.3 + 0.01 * k, y_m=-0.4, axis_deg=None),
                             demo_start_placement=dict(x_m=0.35, y_m=-0.38, axis_deg=None)))

    add("paper", "paper", "gear_insertion", "gear1", [1, 1, 1, 0, 0], tol=0.5)
    add("paper", "paper", "gear_insertion", "gear2", [1, 1, 1, 1, 1], tol=0.5)
    add("paper", "paper", "gear_insertion", "gear1", [1, 1, 1, 1, 1], tol=5.0)  # not an ablation's setting
    add("keypose_2cm", "ablation", "gear_insertion", "gear1", [1, 0, 0, 0, 0], tol=0.5,
        changes=["parse:keypose_distance_m=0.02"])
    add("demo_human_pivot", "strategy", "gear_insertion", "gear1", [1, 1, 1, 1, 1], tol=0.5,
        changes=["demo_strategy=human_pivot"], strategy="human_pivot")
    return pd.DataFrame(rows)


def test_an_ablation_is_compared_with_the_default_on_its_own_instances(tmp_path):
    rows = studies.write(_records(), tmp_path)
    by = {r["study"]: r for r in rows}
    assert set(by) == {"default", "keypose_2cm"}  # the strategy study is Fig. 5(b)'s, not an ablation
    assert (by["default"]["successes"], by["default"]["trials"]) == (3, 5)  # gear1 only, at 0.5 mm
    assert (by["keypose_2cm"]["successes"], by["keypose_2cm"]["diff_pct"]) == (1, -40.0)
    assert by["keypose_2cm"]["change"] == "parse:keypose_distance_m=0.02"
    table = (tmp_path / "ablations.md").read_text()
    assert "| gear insertion 0.5 mm | Ours | keypose_2cm |" in table and "-40.0" in table
    assert "\\toprule" in (tmp_path / "ablations.tex").read_text()
    assert "no disturbance study was run" in (tmp_path / "disturbance.md").read_text()


def test_fig5b_counts_each_demo_strategy_per_gear_and_overall(tmp_path):
    studies.write(_records(), tmp_path)
    s = pd.read_csv(tmp_path / "strategies.csv").set_index(["strategy", "instance"])
    assert (s.loc[("human_naive", "all"), "successes"], s.loc[("human_naive", "all"), "trials"]) == (8, 10)
    assert s.loc[("human_pivot", "gear1"), "success_pct"] == 100.0
    assert ("human_pivot", "gear2") not in s.index


def test_records_without_a_study_are_the_papers():
    df = _records().drop(columns=["study", "study_kind", "study_changes"])
    assert len(studies.paper_study(df)) == len(df)
    assert studies.comparison_rows(df) == []


def test_a_disturbance_is_compared_per_method_and_drawn(tmp_path):
    df = _records()
    push = df[(df.study == "paper") & (df.tolerance_mm == 0.5)].assign(
        study="disturbance", study_kind="disturbance", study_changes=[["trials:disturbance.enabled=true"]] * 10)
    push["success"] = [True, False, False, False, False] * 2
    df = pd.concat([df, push], ignore_index=True)
    rows = [r for r in studies.write(df, tmp_path) if r["kind"] == "disturbance"]
    by = {r["study"]: r for r in rows}
    assert (by["default"]["successes"], by["disturbance"]["successes"], by["disturbance"]["diff_pct"]) == (8, 2, -60.0)
    paths = write_figures(studies.paper_study(df), tmp_path, studies=df)
    assert (tmp_path / "fig5e_disturbance.png") in paths


def test_the_placements_and_strategies_figures_draw_from_the_records(tmp_path):
    df = _records()
    paths = write_figures(studies.paper_study(df), tmp_path, studies=df)
    assert {p.name for p in paths} >= {"fig5a_placements.png", "fig5b_strategies.svg", "fig5e_disturbance.png"}
    assert all(p.stat().st_size > 1000 for p in paths)
