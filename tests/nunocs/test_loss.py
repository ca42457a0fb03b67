"""The symmetric NUNOCS loss: invariant under the category's symmetry group, vectorised correctly."""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from tests.nunocs import synth
from tests.nunocs.conftest import tiny_cfg
from yodo.errors import ConfigError
from yodo.nunocs.loss import (flip_labels, label_bins, nunocs_bins_loss, nunocs_loss, nunocs_regression_loss,
                              scale_loss, symmetry_rotations)


def _labels(n=3, points=64, seed=0):
    return torch.from_numpy(synth.batch(np.random.default_rng(seed), n, points)["nunocs"]).double()


def _rotate(labels, deg):
    a = math.radians(deg)
    r = torch.tensor([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]], dtype=labels.dtype)
    out = labels.clone()
    out[..., :2] = (labels[..., :2] - 0.5) @ r.T + 0.5
    return out


def test_group_is_72_rotations_about_z():
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    assert rots.shape == (72, 2, 2)
    assert torch.allclose(rots[0], torch.eye(2, dtype=torch.float64))
    assert torch.allclose(rots[18], torch.tensor([[0.0, -1.0], [1.0, 0.0]], dtype=torch.float64), atol=1e-12)
    assert symmetry_rotations(synth.SYMMETRY, enabled=False).shape == (1, 2, 2)
    assert symmetry_rotations({"type": "none"}).shape == (1, 2, 2)
    with pytest.raises(ConfigError, match="symmetry.axis"):
        symmetry_rotations({"type": "rotation_z", "axis": [1, 0, 0], "step_deg": 5.0, "order": 72})
    with pytest.raises(ConfigError, match="step_deg"):
        symmetry_rotations({"type": "rotation_z", "axis": [0, 0, 1], "step_deg": 7.0, "order": 72})


@pytest.mark.parametrize("k", [1, 7, 36, 71])
def test_bins_loss_is_invariant_under_the_group_and_not_without_it(k):
    torch.manual_seed(k)
    labels = _labels()
    logits = torch.randn(3, 64, 3, 100, dtype=torch.float64) * 3
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    moved = _rotate(labels, 5.0 * k)
    a, _ = nunocs_bins_loss(logits, labels, rots)
    b, _ = nunocs_bins_loss(logits, moved, rots)
    assert torch.allclose(a, b, rtol=1e-9)
    ident = rots[:1]
    a1, _ = nunocs_bins_loss(logits, labels, ident)
    b1, _ = nunocs_bins_loss(logits, moved, ident)
    assert (a1 - b1).abs().max() > 1.0


def test_bins_loss_matches_a_loop_of_cross_entropies():
    torch.manual_seed(0)
    labels = _labels(2, 32)
    logits = torch.randn(2, 32, 3, 100, dtype=torch.float64)
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    got, idx = nunocs_bins_loss(logits, labels, rots)
    for b in range(2):
        per = []
        for r in rots:
            lab = labels[b].clone()
            lab[:, :2] = ((labels[b, :, :2] - 0.5) @ r.T + 0.5).clamp(0, 1)
            per.append(F.cross_entropy(logits[b].reshape(-1, 100), label_bins(lab, 100).reshape(-1),
                                       reduction="sum"))
        per = torch.stack(per)
        assert torch.allclose(got[b], per.min(), rtol=1e-12)
        assert int(idx[b]) == int(per.argmin())


def test_a_prediction_rotated_by_the_group_costs_nothing_with_the_symmetric_loss():
    labels = _labels()
    pred = _rotate(labels, 90.0)  # the net predicts a symmetric twin of the labels
    logits = F.one_hot(label_bins(pred, 100), 100).double() * 50.0
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    sym, idx = nunocs_bins_loss(logits, labels, rots)
    plain, _ = nunocs_bins_loss(logits, labels, rots[:1])
    assert (sym < 0.05 * plain).all() and (plain > 1000).all()
    assert set(idx.tolist()) <= {17, 18, 19}  # a quarter turn, give or take a bin edge
    reg, ridx = nunocs_regression_loss(pred, labels, rots)
    reg_plain, _ = nunocs_regression_loss(pred, labels, rots[:1])
    assert (reg < 1e-9).all() and (reg_plain > 1.0).all() and (ridx == 18).all()


@pytest.mark.parametrize("kind", ["l1", "l2"])
def test_regression_loss_is_invariant_under_the_group(kind):
    torch.manual_seed(1)
    labels = _labels()
    coords = torch.rand(3, 64, 3, dtype=torch.float64)
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    a, _ = nunocs_regression_loss(coords, labels, rots, kind)
    b, _ = nunocs_regression_loss(coords, _rotate(labels, 25.0), rots, kind)
    assert torch.allclose(a, b, rtol=1e-9)
    a1, _ = nunocs_regression_loss(coords, labels, rots[:1], kind)
    b1, _ = nunocs_regression_loss(coords, _rotate(labels, 25.0), rots[:1], kind)
    assert not torch.allclose(a1, b1, rtol=1e-3)


@pytest.mark.parametrize("k", [0, 13])
def test_the_flip_costs_nothing_only_for_flip_symmetric_samples(k):
    torch.manual_seed(k)
    labels = _labels()
    moved = flip_labels(_rotate(labels, 5.0 * k))  # a half turn about an in-plane axis
    rots = symmetry_rotations(synth.SYMMETRY, dtype=torch.float64)
    flip = torch.tensor([True, False, True])
    logits = torch.randn(3, 64, 3, 100, dtype=torch.float64) * 3
    a, _ = nunocs_bins_loss(logits, labels, rots, flip=flip)
    b, _ = nunocs_bins_loss(logits, moved, rots, flip=flip)
    assert torch.allclose(a[flip], b[flip], rtol=1e-9)
    assert ((a[~flip] - b[~flip]).abs() > 1.0).all()
    a0, _ = nunocs_bins_loss(logits, labels, rots)  # no instance flip-symmetric: Q is the rotations
    b0, _ = nunocs_bins_loss(logits, moved, rots)
    assert ((a0 - b0).abs() > 1.0).all()
    coords = torch.rand(3, 64, 3, dtype=torch.float64)
    ra, _ = nunocs_regression_loss(coords, labels, rots, flip=flip)
    rb, _ = nunocs_regression_loss(coords, moved, rots, flip=flip)
    assert torch.allclose(ra[flip], rb[flip], rtol=1e-9) and ((ra[~flip] - rb[~flip]).abs() > 1e-3).all()
    # a net predicting the flipped twin exactly: free where the flip is a symmetry, and the index
    # says which half of Q (K rotations, then K flipped ones) it came from
    twin = F.one_hot(label_bins(moved, 100), 100).double() * 50.0
    got, idx = nunocs_bins_loss(twin, labels, rots, flip=flip)
    plain, _ = nunocs_bins_loss(twin, labels, rots, flip=~flip)
    assert (got[flip] < 0.05 * plain[flip]).all() and (idx[flip] >= 72).all() and (idx[~flip] < 72).all()


def test_the_flip_is_off_with_the_plain_loss():
    labels = _labels().float()
    moved = flip_labels(labels)
    out = {"logits": F.one_hot(label_bins(moved, 100), 100).float() * 50.0, "scale": torch.ones(3, 3)}
    flip = torch.ones(3, dtype=torch.bool)
    rots = symmetry_rotations(synth.SYMMETRY)
    sym = nunocs_loss(out, labels, torch.ones(3, 3), rots, tiny_cfg(), flip)
    plain = nunocs_loss(out, labels, torch.ones(3, 3), rots[:1], tiny_cfg(symmetric_loss=False), flip)
    assert float(sym["nunocs"]) < 0.05 * float(plain["nunocs"])


def test_total_loss_weights_and_scale_term():
    cfg = tiny_cfg(lambda_nunocs=1.0, lambda_scale=1.0, point_reduction="mean")
    labels = _labels().float()
    s_true = torch.tensor([[1.0, 1.0, 0.25]] * 3)
    s_pred = torch.tensor([[1.0, 1.3, 0.25 + 0.4]] * 3)
    assert torch.allclose(scale_loss(s_pred, s_true), torch.full((3,), 0.5))
    out = {"logits": torch.zeros(3, 64, 3, 100), "scale": s_pred}
    parts = nunocs_loss(out, labels, s_true, symmetry_rotations(synth.SYMMETRY), cfg)
    assert math.isclose(float(parts["nunocs"]), math.log(100), rel_tol=1e-5)  # uniform logits, mean CE
    assert math.isclose(float(parts["scale"]), 0.5, rel_tol=1e-6)
    assert math.isclose(float(parts["loss"]), math.log(100) + 0.5, rel_tol=1e-5)
