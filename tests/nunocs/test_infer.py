"""Inference: the pose comes from the fit, bad input fails loudly, never a NaN pose."""

import numpy as np
import pytest

from tests.nunocs import synth
from yodo.errors import ArtifactError, YodoError
from yodo.nunocs.infer import NunocsInputError, benchmark, load_model, predict


def test_pose_fields_are_consistent(overfit):
    model, _, batch, _ = overfit
    cloud = batch["points"][0]
    pose = predict(model, cloud)
    assert pose.nunocs.shape == (128, 3) and np.array_equal(pose.points, cloud.astype(np.float64))
    assert np.array_equal(pose.indices, np.arange(128))
    assert np.allclose(pose.camera_T_nunocs[:3, :3], pose.R) and np.allclose(pose.camera_T_nunocs[:3, 3], pose.t)
    assert np.allclose(pose.scale, pose.c * pose.s) and pose.s[0] == 1.0
    # model points (box frame, metres) mapped by camera_T_nunocs land on the observed cloud
    box = (pose.nunocs - 0.5) * pose.scale
    mapped = box @ pose.R.T + pose.t
    assert np.sqrt(((mapped - pose.points) ** 2).sum(1).mean()) == pytest.approx(pose.residual_rms, rel=1e-9)


@pytest.mark.parametrize("cloud,needle", [
    (np.zeros((0, 3)), "empty"),
    ([], "empty"),
    (np.ones((3, 3)), "3 finite points"),
    (np.full((50, 3), np.nan), "0 finite points"),
    (np.ones((20, 2)), r"\(N, 3\)"),
    ("abc", "numeric"),
])
def test_bad_clouds_raise_a_yodo_error(overfit, cloud, needle):
    model = overfit[0]
    with pytest.raises(NunocsInputError, match=needle):
        predict(model, cloud)
    assert issubclass(NunocsInputError, YodoError)


def test_nan_points_are_dropped(overfit):
    model, _, batch, _ = overfit
    cloud = batch["points"][1].astype(np.float64)
    dirty = np.insert(cloud, [0, 10, 50], np.nan, axis=0)
    dirty[5, 1] = np.inf
    pose = predict(model, dirty)
    assert np.isfinite(pose.camera_T_nunocs).all() and np.isfinite(pose.scale).all()
    keep = np.isfinite(dirty).all(1)
    assert np.array_equal(pose.points, dirty[keep]) and np.array_equal(pose.indices, np.nonzero(keep)[0])
    clean = predict(model, dirty[keep])
    assert np.allclose(pose.camera_T_nunocs, clean.camera_T_nunocs, atol=1e-12)


def test_large_clouds_are_subsampled_deterministically(overfit):
    model = overfit[0]
    cloud = synth.sample(np.random.default_rng(3), 5000)["points"]
    a, b = predict(model, cloud), predict(model, cloud)
    assert len(a.indices) == (model.cfg.max_points or model.cfg.points) and np.array_equal(a.indices, b.indices)
    assert np.array_equal(a.points, cloud[a.indices].astype(np.float64))
    assert np.array_equal(a.camera_T_nunocs, b.camera_T_nunocs)


def test_missing_and_corrupt_checkpoints(tmp_path):
    path = tmp_path / "nope" / "model.pt"
    with pytest.raises(ArtifactError, match=r"missing checkpoint .*model.pt \(produced by rule 'train_nunocs'\)"):
        load_model(path)
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ArtifactError, match=r"corrupt checkpoint .*rerun rule 'train_nunocs'"):
        load_model(bad)


def test_benchmark_reports_milliseconds(overfit):
    model, _, batch, _ = overfit
    ms = benchmark(model, list(batch["points"][:3]), warmup=1)
    assert 0 < ms < 5000
