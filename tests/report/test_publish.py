import json

import pytest

from yodo.errors import ArtifactError, YodoError
from yodo.report.publish import BEGIN, END, publish


def _summary(tmp_path):
    rows = [dict(table="I", method="ours", tolerance_mm=None, successes=9, trials=10, rate=0.9, ci_low=0.596,
                 ci_high=0.982, paper_rate=1.0),
            dict(table="I", method="don", tolerance_mm=None, successes=0, trials=0, rate=None, ci_low=None,
                 ci_high=None, paper_rate=0.178),
            dict(table="III", method="ours", tolerance_mm=0.5, successes=29, trials=35, rate=29 / 35,
                 ci_low=0.67, ci_high=0.92, paper_rate=0.829)]
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "summary.json").write_text(json.dumps({"rows": rows}))
    return tmp_path / "paper"


def test_the_readme_block_is_replaced_with_the_runs_totals(tmp_path):
    paper = _summary(tmp_path)
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{BEGIN}\nold numbers\n{END}\noutro\n")
    text = publish(readme, paper, "conf/pipeline/default.yaml", commit="abc1234")
    assert text.startswith("intro\n") and text.endswith(f"{END}\noutro\n") and "old numbers" not in text
    assert "commit `abc1234`" in text and "--configfile conf/pipeline/default.yaml" in text
    assert "| Ours | - | 90.0 [59.6, 98.2] | 9/10 | 100.0 |" in text
    assert "| DON | - | not run | 0/0 | 17.8 |" in text
    assert "| Ours | 0.5 mm | 82.9 [67.0, 92.0] | 29/35 | 82.9 |" in text
    assert publish(readme, paper, "conf/pipeline/default.yaml", commit="abc1234") == text  # idempotent


def test_no_markers_or_no_summary_is_one_clear_error(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no markers\n")
    with pytest.raises(YodoError, match="markers"):
        publish(readme, _summary(tmp_path), "c.yaml", commit="x")
    readme.write_text(f"{BEGIN}\n{END}\n")
    with pytest.raises(ArtifactError, match="rule 'tables'"):
        publish(readme, tmp_path / "none", "c.yaml", commit="x")
