"""The polarity stage: which end of the fitted box is up."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.nunocs import synth
from tests.nunocs.conftest import compose_train
from yodo.nunocs.infer import load_model, polarity, predict
from yodo.nunocs.polarity import FLIP, PolarityNet, end_features
from yodo.nunocs.train import train


def test_turning_the_box_over_swaps_the_ends_and_negates_the_logit():
    torch.manual_seed(0)
    net = PolarityNet([16, 32]).eval()
    f = torch.randn(4, 2, 24, 5)
    assert torch.allclose(net(f), -net(f.flip(1)), atol=1e-6)
    # A disk on the box's top face: seen from the box as fitted it is the top end, at depth 0 below
    # the face; seen from the same box turned over it is the bottom end, and the top end is empty.
    rng = np.random.default_rng(0)
    th, rad = rng.uniform(0, 2 * np.pi, 200), 0.01 * np.sqrt(rng.uniform(size=200))
    disk = np.c_[rad * np.cos(th), rad * np.sin(th), np.full(200, 0.02)]
    R = synth.random_rotation(rng)
    t = np.array([0.1, -0.05, 0.6])
    pts, ext = (disk @ R.T + t)[None], np.array([[0.03, 0.03, 0.04]])
    up = end_features(pts, R[None], t[None], ext, 32, rng)
    down = end_features(pts, (R @ FLIP)[None], t[None], ext, 32, rng)
    assert np.allclose(up[0, 0, :, 2], 0.0, atol=1e-6) and (up[0, 0, :, 4] == 1).all()
    assert (up[0, 1] == 0).all()
    assert (down[0, 0] == 0).all() and np.allclose(down[0, 1, :, 2], 0.0, atol=1e-6)
    radii = np.hypot(disk[:, 0], disk[:, 1]) / 0.02  # metric radius feature: the disk's own points
    for f in (up[0, 0, :, 1], down[0, 1, :, 1]):
        assert np.abs(f[:, None] - radii[None]).min(axis=1).max() < 1e-5


@pytest.fixture(scope="module")
def hub_data(tmp_path_factory):
    """Annuli with a hub on top: an up that the plain loss cannot see past the symmetry about z."""
    return synth.write_dataset(tmp_path_factory.mktemp("hub_data"), 400, 100, n_points=256, seed=3, hub=0.004)


def test_learns_which_end_is_up_and_turns_the_fit_over(tmp_path, hub_data):
    out = tmp_path / "m"
    log = train(compose_train("nunocs=smoke", f"data_dir={hub_data}", f"assets_dir={hub_data / 'assets'}",
                              f"out_dir={out}", "progress=false", "nunocs.num_samples=400", "nunocs.epochs=1",
                              "nunocs.polarity_epochs=4", "nunocs.polarity_end_points=48",
                              "nunocs.polarity_points=256", "nunocs.val_fraction=0.25"))
    pol = log["polarity"]
    assert pol["trained"] and pol["epochs"][-1]["val_accuracy"] >= 0.85, pol
    m = load_model(out / "model.pt")
    assert m.polarity is not None
    # predict takes the stage's word: the box as fitted without it, turned over where it says so.
    plain = load_model(out / "model.pt")
    plain.polarity = None
    rng = np.random.default_rng(11)
    turned = 0
    for _ in range(10):
        cloud = synth.sample(rng, 256, hub=0.004)["points"]
        pose, before = predict(m, cloud), predict(plain, cloud)
        assert 0.0 <= pose.upside_down_p <= 1.0 and before.upside_down_p is None
        expect = before.R @ FLIP if pose.upside_down_p > 0.5 else before.R
        assert np.allclose(pose.R, expect) and np.allclose(pose.t, before.t)
        turned += pose.upside_down_p > 0.5
        # The stage on its own, for a box pose from elsewhere (a hold carried into another view):
        # the fitted box gives predict's answer; the box turned over, the other one.
        fitted = np.eye(4)
        fitted[:3, :3], fitted[:3, 3] = before.R, before.t
        assert polarity(m, cloud, fitted, before.scale) == pytest.approx(pose.upside_down_p)
        if abs(pose.upside_down_p - 0.5) > 0.3:
            over = polarity(m, cloud, fitted @ np.diag([1.0, -1.0, -1.0, 1.0]), before.scale)
            assert (over > 0.5) != (pose.upside_down_p > 0.5)
        assert polarity(plain, cloud, fitted, before.scale) is None
    assert 0 < turned < 10  # both branches ran


def test_no_stage_without_an_up_or_when_disabled(tmp_path, synth_data, hub_data):
    common = ["nunocs=smoke", "progress=false", "nunocs.num_samples=40", "nunocs.epochs=1", "nunocs.polarity_epochs=1"]
    log = train(compose_train(*common, f"data_dir={synth_data}", f"assets_dir={synth_data / 'assets'}",
                              f"out_dir={tmp_path / 'a'}"))
    assert log["polarity"] == {"trained": False, "reason": "no instance has an up"}
    assert load_model(tmp_path / "a" / "model.pt").polarity is None
    log = train(compose_train(*common, f"data_dir={hub_data}", f"assets_dir={hub_data / 'assets'}",
                              f"out_dir={tmp_path / 'b'}", "nunocs.polarity=false"))
    assert log["polarity"]["reason"] == "disabled"
    m = load_model(tmp_path / "b" / "model.pt")
    assert m.polarity is None and predict(m, synth.sample(np.random.default_rng(0), 128)["points"]).upside_down_p is None
