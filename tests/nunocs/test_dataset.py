"""The shard reader: lazy, validated, deterministic batches."""

import json
import shutil

import numpy as np
import pytest

from tests.nunocs import synth
from yodo.errors import ArtifactError
from yodo.nunocs.dataset import NunocsDataset


def test_reads_lazily_and_in_order(synth_data):
    ds = NunocsDataset(synth_data)
    assert len(ds) == 60 and ds.category == "gear" and ds.symmetry["order"] == 72
    assert not ds._cache  # nothing decoded yet
    got = ds.get(np.array([45, 3, 21]))
    assert set(ds._cache) == {0, 1, 2}
    with np.load(synth_data / "shard_00002.npz") as z:
        assert np.array_equal(got["points"][0], z["points"][5])
        assert np.array_equal(got["nunocs"][0], z["nunocs"][5])
    with np.load(synth_data / "shard_00000.npz") as z:
        assert np.array_equal(got["camera_T_nunocs"][1], z["camera_T_nunocs"][3])
    assert len(NunocsDataset(synth_data, num_samples=25)) == 25
    assert len(NunocsDataset(synth_data, num_samples=10**6)) == 60


def test_batches_cover_each_sample_once_and_are_deterministic(synth_data):
    ds = NunocsDataset(synth_data)
    train, val = ds.split(0.1)
    assert len(train) == 54 and list(val) == list(range(54, 60))

    def epoch(seed, window):
        return [b for b in ds.iter_batches(train, 16, np.random.default_rng(seed), 64, window=window)]

    a, b = epoch(3, 1), epoch(3, 1)
    ids = np.concatenate([x["ids"] for x in a])
    assert sorted(ids) == list(train) and list(ids) != list(train)  # shuffled, complete
    assert all(np.array_equal(x["points"], y["points"]) for x, y in zip(a, b))
    assert a[0]["points"].shape == (16, 64, 3) and a[0]["nunocs"].shape == (16, 64, 3)
    full = np.concatenate([x["ids"] for x in epoch(3, 64)])
    assert sorted(full) == list(train)
    # a subset of a cloud's points keeps each point with its own label
    one = ds.get(np.array([a[0]["ids"][0]]))
    rows = {tuple(p): tuple(u) for p, u in zip(one["points"][0], one["nunocs"][0])}
    assert all(rows[tuple(p)] == tuple(u) for p, u in zip(a[0]["points"][0], a[0]["nunocs"][0]))
    up = next(ds.iter_batches(train[:4], 4, None, 300))
    assert up["points"].shape == (4, 300, 3)  # resampled with replacement


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_missing_manifest_and_missing_shard(tmp_path, synth_data):
    with pytest.raises(ArtifactError, match=r"missing artifact .*manifest.json \(produced by rule 'datagen'\)"):
        NunocsDataset(tmp_path / "nothing")
    d = _copy(synth_data, tmp_path / "d")
    (d / "shard_00001.npz").unlink()
    with pytest.raises(ArtifactError, match=r"missing shard .*shard_00001.npz.*rerun rule 'datagen'"):
        NunocsDataset(d)


def test_corrupt_shard_names_the_file(tmp_path, synth_data):
    d = _copy(synth_data, tmp_path / "d")
    data = (d / "shard_00001.npz").read_bytes()
    (d / "shard_00001.npz").write_bytes(data[: len(data) // 2])
    ds = NunocsDataset(d)
    ds.get(np.array([0]))  # other shards still fine
    with pytest.raises(ArtifactError, match=r"corrupt shard .*shard_00001.npz: sha256.*rerun rule 'datagen'"):
        ds.get(np.array([25]))
    ds = NunocsDataset(d, verify_sha256=False)
    with pytest.raises(ArtifactError, match=r"corrupt shard .*shard_00001.npz.*rerun rule 'datagen'"):
        ds.get(np.array([25]))


def test_bad_arrays_are_rejected(tmp_path):
    d = synth.write_dataset(tmp_path / "d", 10, 10, n_points=32)
    with np.load(d / "shard_00000.npz") as z:
        arrays = {k: z[k] for k in z.files}
    m = json.loads((d / "manifest.json").read_text())
    m["shards"][0].pop("sha256")
    (d / "manifest.json").write_text(json.dumps(m))
    for key, value, needle in [("nunocs", arrays["nunocs"] + 2.0, "outside"),
                               ("points", arrays["points"][:, :16], "shape"),
                               ("scale", arrays["scale"] * np.nan, "non-finite")]:
        np.savez_compressed(d / "shard_00000.npz", **{**arrays, key: value})
        with pytest.raises(ArtifactError, match=needle):
            NunocsDataset(d).get(np.array([0]))
    bad = dict(arrays)
    bad.pop("scale")
    np.savez_compressed(d / "shard_00000.npz", **bad)
    with pytest.raises(ArtifactError, match="missing arrays"):
        NunocsDataset(d).get(np.array([0]))
    (d / "manifest.json").write_text("{not json")
    with pytest.raises(ArtifactError, match="corrupt artifact"):
        NunocsDataset(d)
