"""The kPAM keypoint net: integral heatmap regression on an object crop (Manuelli et al. 2019,
after Sun et al. 2018), at a CPU size.

Input: the crop of gray, depth and the segmentation mask (``yodo.baselines.crop``); the depth
channel is the depth relative to the object's median depth, over ``depth_scale_m``. A small
encoder-decoder (stride-2 stages, skip connections back to ``crop / heatmap_stride``) gives per
keypoint a heatmap, a depth map and, for kPAM 2.0, a 3-channel axis map. The keypoint's pixel is
the softmax-weighted mean of the heatmap's cell centres, its depth (and axis) the same weighting
of its depth (axis) map; the pixel and depth are lifted to 3D with the camera's intrinsics.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from yodo.baselines import crop_net
from yodo.baselines.crop_net import CropTrunk
from yodo.baselines.kpam.configuration_kpam import KpamNetConfig


class KeypointNet(CropTrunk):
    def __init__(self, cfg: KpamNetConfig, keypoints: int, oriented: bool):
        super().__init__(cfg.widths, cfg.heatmap_stride)
        self.keypoints, self.oriented = keypoints, oriented
        per = 2 + (3 if oriented else 0)
        self.head = nn.Conv2d(self.out_channels, keypoints * per, 1)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.head(self.features(x))
        B, _, h, w = out.shape
        K = self.keypoints
        res = dict(heat=out[:, :K], depth=out[:, K:2 * K])
        if self.oriented:
            res["axis"] = out[:, 2 * K:].reshape(B, K, 3, h, w)
        return res


def integrate(out: dict[str, torch.Tensor], crop_size: int) -> dict[str, torch.Tensor]:
    """Each keypoint's crop pixel (B, K, 2) (crop pixel i centred at i), its normalised depth
    (B, K) and, if oriented, its unit axis (B, K, 3): expectations under the heatmap's softmax."""
    heat = out["heat"]
    B, K, h, w = heat.shape
    p = torch.softmax(heat.reshape(B, K, h * w), dim=-1).reshape(B, K, h, w)
    stride = crop_size / w
    xs = (torch.arange(w, dtype=heat.dtype) + 0.5) * stride - 0.5
    ys = (torch.arange(h, dtype=heat.dtype) + 0.5) * stride - 0.5
    uv = torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], -1)
    res = dict(uv=uv, depth=(p * out["depth"]).sum((2, 3)), prob=p)
    if "axis" in out:
        a = (p[:, :, None] * out["axis"]).sum((3, 4))
        res["axis"] = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    return res


def net_input(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, d_ref: np.ndarray,
              cfg: KpamNetConfig) -> torch.Tensor:
    return crop_net.net_input(gray, depth, mask, d_ref, cfg.depth_scale_m)
