"""Training: the overfit sanity check, augmentation consistency, schedule, determinism, checkpoint."""

import json

import numpy as np
import pytest
import torch

from tests.nunocs import synth
from tests.nunocs.conftest import compose_train
from yodo.nunocs.infer import load_model, predict
from yodo.nunocs.train import augment, lr_at, measure_throughput, train


def test_overfit_drives_the_loss_down_and_recovers_the_pose(overfit):
    model, cfg, batch, losses = overfit
    assert losses[-1] < 0.5 * losses[0], (losses[0], losses[-1])
    for j in range(3):
        pose = predict(model, batch["points"][j])
        T = batch["camera_T_nunocs"][j]
        axis_err = np.degrees(np.arccos(np.clip(pose.R[:, 2] @ T[:3, 2], -1, 1)))
        assert axis_err < 3.0  # the symmetry axis; the spin about it is free for these gears
        assert np.linalg.norm(pose.t - T[:3, 3]) < 0.004  # metres
        assert np.allclose(pose.scale[:2], batch["extents"][j][:2], rtol=0.05)
        assert abs(pose.scale[2] - batch["extents"][j][2]) < 0.004
        assert np.isclose(np.linalg.det(pose.R), 1.0) and pose.residual_rms < 0.004


def test_augmentation_moves_cloud_and_pose_together():
    b = synth.batch(np.random.default_rng(2), 4, 64)
    pts, T = augment(b["points"], b["camera_T_nunocs"], np.random.default_rng(0), 45.0, 0.05)
    assert not np.allclose(pts, b["points"], atol=1e-3)
    model_pts = (b["nunocs"] - 0.5) * b["extents"][:, None, :]  # the labels are unchanged
    for i in range(4):
        assert np.allclose(model_pts[i] @ T[i, :3, :3].T + T[i, :3, 3], pts[i], atol=1e-5)
        assert np.allclose(T[i, :3, :3] @ T[i, :3, :3].T, np.eye(3), atol=1e-5)


def test_learning_rate_schedule():
    cfg = compose_train("nunocs=paper").nunocs
    assert [lr_at(cfg, e) for e in (0, 49, 50, 79, 80, 99)] == pytest.approx([1e-2, 1e-2, 1e-3, 1e-3, 1e-4, 1e-4])
    cfg.epochs = 1
    assert lr_at(cfg, 0) == pytest.approx(1e-2)


def _smoke(tmp_path, data, name, *extra):
    cfg = compose_train("nunocs=smoke", f"data_dir={data}", f"assets_dir={data / 'assets'}",
                        f"out_dir={tmp_path / name}", "progress=false",
                        "nunocs.num_threads=1", "nunocs.num_samples=40", "nunocs.epochs=2", *extra)
    train(cfg)
    return tmp_path / name


def test_same_seed_same_weights_and_checkpoint_roundtrip(tmp_path, synth_data):
    a = _smoke(tmp_path, synth_data, "a")
    b = _smoke(tmp_path, synth_data, "b")
    c = _smoke(tmp_path, synth_data, "c", "seed=1")
    sa, sb, sc = (torch.load(p / "model.pt", weights_only=True)["state_dict"] for p in (a, b, c))
    assert sa.keys() == sb.keys()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)
    log = json.loads((a / "train_log.json").read_text())
    assert [e["epoch"] for e in log["epochs"]] == [1, 2]
    assert all(np.isfinite(e["loss"]) and e["samples_per_s"] > 0 and "val_loss" in e for e in log["epochs"])
    assert log["samples_train"] + log["samples_val"] == 40
    m = load_model(a / "model.pt")
    assert m.category == "gear" and m.symmetry["order"] == 72 and m.cfg.profile == "smoke"
    assert not list(a.glob(".model.pt.*"))  # no temp file left behind
    cloud = synth.sample(np.random.default_rng(5), 128)["points"]
    p1, p2 = predict(m, cloud), predict(load_model(a / "model.pt"), cloud)
    assert np.array_equal(p1.camera_T_nunocs, p2.camera_T_nunocs)


@pytest.mark.parametrize("override", ["nunocs.head=regression", "nunocs.symmetric_loss=false"])
def test_ablations_compose_and_train(tmp_path, synth_data, override):
    out = _smoke(tmp_path, synth_data, "abl", override, "nunocs.epochs=1")
    m = load_model(out / "model.pt")
    key, value = override.split("=")
    assert str(getattr(m.cfg, key.split(".")[1])).lower() == value
    pose = predict(m, synth.sample(np.random.default_rng(0), 128)["points"])
    assert np.isfinite(pose.camera_T_nunocs).all()


def test_category_mismatch_is_a_config_error(tmp_path, synth_data):
    from yodo.errors import ConfigError

    cfg = compose_train("category=battery", "nunocs=smoke", f"data_dir={synth_data}", f"out_dir={tmp_path}")
    with pytest.raises(ConfigError, match="data_dir"):
        train(cfg)


def test_measure_throughput_is_positive():
    cfg = compose_train("nunocs=smoke").nunocs
    assert measure_throughput(cfg, 0.2, threads=1) > 0
