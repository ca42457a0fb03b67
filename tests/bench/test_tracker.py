"""`yodo bench tracker` end to end on a short sequence."""

from __future__ import annotations

from yodo.bench.tracker import run


def test_per_sequence_rows_say_where_it_went_wrong(built_assets, tmp_path):
    for category, (path, _) in built_assets.items():
        (tmp_path / category).symlink_to(path)
    # 12 frames for a 200-frame motion: fast enough to lose the gear.
    out = run(["sequences=1", "frames=12", f"assets={tmp_path}"])
    (row,) = out["per_sequence"]
    assert out["lost_tracks"] == int(row["lost"])
    assert 1 <= row["rot_err_deg_max_at"] <= 11
    if row["lost"]:
        assert 1 <= row["lost_at"] <= 11 and row["lost_reason"]
    else:
        assert row["lost_at"] is None and row["lost_reason"] == ""
