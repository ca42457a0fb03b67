"""Shared fixtures: a synthetic shard dataset and a model overfit on 8 synthetic clouds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.nunocs import synth


def tiny_cfg(**kw):
    from yodo.nunocs.configuration_nunocs import NunocsConfig

    base = dict(point_widths=[32, 64, 128], head_widths=[64, 64], scale_widths=[32], points=128,
                augment_rotation_deg=0.0, augment_translation_m=0.0, num_threads=1)
    base.update(kw)
    return NunocsConfig(**base)


@pytest.fixture(scope="session")
def synth_data(tmp_path_factory):
    """60 synthetic gear-like samples of 128 points in 3 shards (datagen layout)."""
    return synth.write_dataset(tmp_path_factory.mktemp("nunocs_data"), 60, 20, n_points=128, seed=0)


@pytest.fixture(scope="session")
def overfit():
    """(model, cfg, batch, losses): 8 clouds, 100 Adam steps, BatchNorm stats recalibrated."""
    from yodo.nunocs.infer import as_model
    from yodo.nunocs.loss import symmetry_rotations
    from yodo.nunocs.model import NunocsNet
    from yodo.nunocs.train import make_optimizer, recalibrate_batchnorm, seed_everything, train_step

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = tiny_cfg()
        rng = seed_everything(0)
        batch = synth.batch(np.random.default_rng(1), 8, 128)
        net = NunocsNet(cfg)
        opt = make_optimizer(net, cfg)
        rots = symmetry_rotations(synth.SYMMETRY)
        losses = [train_step(net, opt, batch, rots, cfg, rng, "cpu")["loss"] for _ in range(100)]
        recalibrate_batchnorm(net, [batch], cfg, rng, "cpu")
    finally:
        torch.set_num_threads(old)
    return as_model(net, "gear", synth.SYMMETRY), cfg, batch, losses


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Tests run on one torch thread: on a shared 2-core machine two threads can be 10x slower."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def compose_train(*overrides: str):
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    return compose(STAGES["train-nunocs"], list(overrides))
