import json

import pandas as pd

from yodo.trials.tables import TablesConfig, run_stage


def _records(path, method, task, tol, instance, outcomes):
    rows = [dict(method=method, task=task, tolerance_mm=tol, layout="open", instance=instance,
                 trial=k, success=ok, failure_reason=None if ok else "stuck_on_top")
            for k, ok in enumerate(outcomes)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return str(path)


def test_tables_count_successes_per_instance_and_in_total(tmp_path):
    inputs = [_records(tmp_path / "a.jsonl", "ours", "gear_insertion", 0.5, "gear1", [1, 1, 0, 1, 1]),
              _records(tmp_path / "b.jsonl", "ours", "gear_insertion", 0.5, "gear2", [1, 0, 0, 0, 0]),
              _records(tmp_path / "c.jsonl", "ours", "battery_standing", None, "battery1", [1] * 5)]
    run_stage(TablesConfig(inputs=inputs, out_dir=str(tmp_path / "tables"), paper_dir=str(tmp_path / "paper")))
    md = (tmp_path / "tables" / "trials.md").read_text()
    assert "| ours | 0.5 mm | open | 4/5 | 1/5 | 50.0 % | stuck_on_top 5 |" in md
    assert "| ours | - | open | 5/5 | 100.0 % | - |" in md
    csv = pd.read_csv(tmp_path / "tables" / "trials.csv")
    assert csv.successes.sum() == 10 and csv.trials.sum() == 15
