import numpy as np
import pytest
import torch

from yodo.baselines.kpam.configuration_kpam import KpamNetConfig
from yodo.baselines.crop_net import lift
from yodo.baselines.kpam.modeling_kpam import KeypointNet, integrate
from yodo.observation import Intrinsics
from yodo.perception.cloud import project


def test_a_peaked_heatmap_integrates_to_its_cell_centre_and_depth():
    heat = torch.full((1, 2, 8, 8), -50.0)
    heat[0, 0, 2, 5] = 50.0
    heat[0, 1, 7, 0] = 50.0
    depth = torch.zeros((1, 2, 8, 8))
    depth[0, 0, 2, 5] = 0.3
    res = integrate(dict(heat=heat, depth=depth), crop_size=16)
    # heatmap cell j (stride 2) is centred at crop coordinate 2 j + 0.5
    assert res["uv"][0, 0].tolist() == pytest.approx([10.5, 4.5], abs=1e-4)
    assert res["uv"][0, 1].tolist() == pytest.approx([0.5, 14.5], abs=1e-4)
    assert float(res["depth"][0, 0]) == pytest.approx(0.3, abs=1e-4)


def test_lift_inverts_the_projection():
    K = Intrinsics(700.0, 700.0, 320.0, 240.0, 640, 480)
    pts = np.array([[0.01, -0.02, 0.8], [0.1, 0.05, 1.1]])
    assert lift(project(pts, K), pts[:, 2], K) == pytest.approx(pts)


@pytest.mark.parametrize("oriented", [False, True])
def test_the_net_gives_a_heatmap_per_keypoint_at_its_stride(oriented):
    cfg = KpamNetConfig(widths=[4, 8, 8], heatmap_stride=2)
    out = KeypointNet(cfg, 2, oriented).eval()(torch.zeros(3, 3, 32, 32))
    assert out["heat"].shape == out["depth"].shape == (3, 2, 16, 16)
    assert ("axis" in out) == oriented
    if oriented:
        axis = integrate(out, 32)["axis"]
        assert torch.allclose(axis.norm(dim=-1), torch.ones(3, 2), atol=1e-5)
