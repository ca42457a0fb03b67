"""Inference: the pose comes from the fit, bad input fails loudly, never a NaN pose."""

import numpy as np
import pytest
import torch

from tests.nunocs import synth
from tests.nunocs.conftest import tiny_cfg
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


def test_axis_error_is_unsigned_only_for_flip_symmetric_instances():
    from scipy.spatial.transform import Rotation

    from yodo.nunocs.evaluate import z_axis_angle_deg

    eye = np.eye(3)
    for tilt in (0.0, 30.0, 150.0, 180.0):
        R = Rotation.from_euler("xz", [tilt, 40.0], degrees=True).as_matrix()  # the spin about z is free
        assert z_axis_angle_deg(R, eye) == pytest.approx(tilt, abs=1e-6)
        assert z_axis_angle_deg(R, eye, flip_symmetric=True) == pytest.approx(min(tilt, 180.0 - tilt), abs=1e-6)


class _FixedOutput(torch.nn.Module):
    """Stands in for the net: the same output whatever the cloud."""

    def __init__(self, cfg, out):
        super().__init__()
        from yodo.nunocs.model import NunocsNet

        self.cfg, self.out, self.decoder = cfg, out, NunocsNet(cfg)
        self.anchor = torch.nn.Parameter(torch.zeros(1))  # predict asks the parameters for a device

    def forward(self, points):
        return self.out

    def predict_coords(self, out):
        return self.decoder.predict_coords(out)


def _two_moded_z(labels, up_share, rng):
    """Bin logits at the labels in x, y; in z two modes, at u and 1 - u, the true one stronger on
    ``up_share`` of the points and weaker on the rest (a view that hardly shows which end is up)."""
    n, nb = len(labels), 100
    logits = torch.full((1, n, 3, nb), -30.0, dtype=torch.float64)
    idx = np.clip((labels * nb).astype(int), 0, nb - 1)
    rows = np.arange(n)
    for axis in (0, 1):
        logits[0, rows, axis, idx[:, axis]] = 0.0
    up = rng.random(n) < up_share
    logits[0, rows, 2, idx[:, 2]] = torch.from_numpy(np.where(up, 0.0, -0.5))
    logits[0, rows, 2, nb - 1 - idx[:, 2]] = torch.from_numpy(np.where(up, -0.5, 0.0))
    return logits


@pytest.mark.parametrize("up_share", [0.3, 0.7])
def test_consistent_axis_decides_up_once_per_cloud(up_share):
    from yodo.nunocs.evaluate import z_axis_angle_deg
    from yodo.nunocs.infer import as_model

    rng = np.random.default_rng(3)
    s = synth.sample(rng, 128)
    out = {"logits": _two_moded_z(s["nunocs"].astype(np.float64), up_share, rng),
           "scale": torch.from_numpy(s["scale"][None].astype(np.float64))}
    R_true = s["camera_T_nunocs"][:3, :3].astype(np.float64)
    errors = {}
    for consistent in (False, True):
        cfg = tiny_cfg(bins=100, consistent_axis=consistent)
        pose = predict(as_model(_FixedOutput(cfg, out)), s["points"])
        errors[consistent] = z_axis_angle_deg(pose.R, R_true)
    assert min(errors[False], 180.0 - errors[False]) > 5.0  # the per-point modes mix and tilt the axis
    expected = 0.0 if up_share > 0.5 else 180.0  # the majority of the net's z evidence wins
    assert abs(errors[True] - expected) < 2.0, errors
