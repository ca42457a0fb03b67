"""yodo.io: a directory artifact appears only whole, and a failed build loses nothing."""

import pytest

from yodo.io import staged_directory


def test_staged_directory_appears_whole(tmp_path):
    out = tmp_path / "data"
    with staged_directory(out) as stage:
        assert not out.exists()  # nothing at the final path while the build runs
        (stage / "shard_00000.npz").write_bytes(b"x")
        (stage / "manifest.json").write_text("{}")
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "shard_00000.npz"]
    assert not list(tmp_path.glob(".*.partial"))


def test_failed_build_keeps_the_previous_artifact(tmp_path):
    out = tmp_path / "data"
    out.mkdir()
    (out / "manifest.json").write_text("old")
    with pytest.raises(RuntimeError):
        with staged_directory(out) as stage:
            (stage / "shard_00000.npz").write_bytes(b"half")
            raise RuntimeError("killed")
    assert [p.name for p in out.iterdir()] == ["manifest.json"]
    assert (out / "manifest.json").read_text() == "old"
    assert not list(tmp_path.glob(".*.partial"))


def test_a_rebuild_replaces_the_artifact_and_a_stale_stage(tmp_path):
    out = tmp_path / "data"
    out.mkdir()
    (out / "shard_00009.npz").write_bytes(b"old")
    stale = tmp_path / ".data.abc123.partial"  # what a killed run leaves
    stale.mkdir()
    with staged_directory(out) as stage:
        (stage / "manifest.json").write_text("new")
    assert [p.name for p in out.iterdir()] == ["manifest.json"]
    assert not stale.exists()
