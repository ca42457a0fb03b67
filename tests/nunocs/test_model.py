"""The PointNet NUNOCS Net: shapes, input-normalisation invariances, decoding."""

import numpy as np
import pytest
import torch

from tests.nunocs.conftest import tiny_cfg
from yodo.nunocs.model import NunocsNet, bin_centers, decode_bins


@pytest.mark.parametrize("head", ["bins", "regression"])
def test_shapes_for_any_cloud_size(head):
    torch.manual_seed(0)
    net = NunocsNet(tiny_cfg(head=head)).eval()
    for n in (17, 128, 300):
        out = net(torch.randn(2, n, 3) * 0.03)
        key = "logits" if head == "bins" else "coords"
        assert out[key].shape == ((2, n, 3, 100) if head == "bins" else (2, n, 3))
        assert out["scale"].shape == (2, 3) and torch.all(out["scale"][:, 0] == 1) and torch.all(out["scale"] > 0)
        coords, conf = net.predict_coords(out)
        assert coords.shape == (2, n, 3) and conf.shape == (2, n)
        assert coords.min() >= 0 and coords.max() <= 1


def test_split_head_layer_equals_the_concatenation():
    torch.manual_seed(0)
    net = NunocsNet(tiny_cfg(norm="none")).eval()
    local, g = torch.randn(2, 5, 32), torch.randn(2, 128)
    split = net.head_local(local) + net.head_global(g)[:, None, :]
    w = torch.cat([net.head_local.weight, net.head_global.weight], dim=1)
    cat = torch.cat([local, g[:, None, :].expand(2, 5, 128)], dim=-1) @ w.T + net.head_local.bias
    assert torch.allclose(split, cat, atol=1e-5)


def test_output_is_invariant_to_translation_and_scale_of_the_input():
    torch.manual_seed(0)
    net = NunocsNet(tiny_cfg()).eval()
    x = torch.randn(1, 64, 3, dtype=torch.float64) * 0.03
    net = net.double()
    a = net(x)
    b = net(x * 3.0 + torch.tensor([0.1, -0.2, 0.7], dtype=torch.float64))
    assert torch.allclose(a["logits"], b["logits"], atol=1e-8)
    assert torch.allclose(a["scale"], b["scale"], atol=1e-10)
    net2 = NunocsNet(tiny_cfg(normalize_radius=False)).eval().double()
    c, d = net2(x), net2(x + 0.5)
    assert torch.allclose(c["logits"], d["logits"], atol=1e-8)


def test_decodes():
    centers = bin_centers(100, dtype=torch.float64)
    target = 0.4237
    logits = (-((centers - target) ** 2) / (2 * 0.01 ** 2)).expand(1, 3, 100).clone()
    for mode, tol in [("argmax", 0.005), ("expectation", 1e-4), ("window", 1e-3)]:
        got, conf = decode_bins(logits, mode, 3)
        assert torch.allclose(got, torch.full((1, 3), target, dtype=torch.float64), atol=tol), mode
    # two modes: the full expectation falls between them, the window decode keeps the stronger one
    bimodal = torch.logaddexp(logits, (-((centers - 0.9) ** 2) / (2 * 0.01 ** 2)) - 0.5)
    e, _ = decode_bins(bimodal, "expectation")
    w, _ = decode_bins(bimodal, "window", 3)
    assert abs(float(e[0, 0]) - target) > 0.1 and abs(float(w[0, 0]) - target) < 2e-3
    edge = torch.full((1, 3, 100), -50.0, dtype=torch.float64)
    edge[..., 0] = 0.0
    w, _ = decode_bins(edge, "window", 3)
    assert torch.allclose(w, torch.full((1, 3), 0.005, dtype=torch.float64))
    assert np.isfinite(w.numpy()).all()
