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

from yodo.baselines.kpam.configuration_kpam import KpamNetConfig


def _block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class KeypointNet(nn.Module):
    def __init__(self, cfg: KpamNetConfig, keypoints: int, oriented: bool):
        super().__init__()
        w = list(cfg.widths)
        self.keypoints, self.oriented = keypoints, oriented
        self.stem = _block(3, w[0])
        self.down = nn.ModuleList(nn.Sequential(_block(a, b, 2), _block(b, b)) for a, b in zip(w, w[1:]))
        # Back up to 1 / heatmap_stride: each step doubles and adds the encoder's map there.
        levels = len(w) - 1 - int(np.log2(cfg.heatmap_stride))
        self.up = nn.ModuleList(_block(w[-1 - i], w[-2 - i]) for i in range(levels))
        per = 2 + (3 if oriented else 0)
        self.head = nn.Conv2d(w[-1 - levels], keypoints * per, 1)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        skips = [self.stem(x)]
        for stage in self.down:
            skips.append(stage(skips[-1]))
        y = skips[-1]
        for i, step in enumerate(self.up):
            y = nn.functional.interpolate(step(y), scale_factor=2, mode="nearest") + skips[-2 - i]
        out = self.head(y)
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


def reference_depth(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(B,) the median depth of each crop's object pixels with depth (its whole crop's if none)."""
    out = np.empty(len(depth), np.float32)
    for i, (d, m) in enumerate(zip(depth, mask)):
        v = d[m & (d > 0)]
        if v.size == 0:
            v = d[d > 0]
        out[i] = np.median(v) if v.size else 1.0
    return out


def net_input(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, d_ref: np.ndarray,
              cfg: KpamNetConfig) -> torch.Tensor:
    """(B, 3, S, S): gray in [-0.5, 0.5], depth relative to d_ref in depth_scale_m (0 where
    missing, clipped to +-4), the mask."""
    g = gray.astype(np.float32) / 255.0 - 0.5
    d = np.where(depth > 0, (depth - d_ref[:, None, None]) / cfg.depth_scale_m, 0.0)
    x = np.stack([g, np.clip(d, -4.0, 4.0), mask.astype(np.float32)], 1)
    return torch.from_numpy(np.ascontiguousarray(x, np.float32))


def lift(uv: np.ndarray, depth: np.ndarray, K) -> np.ndarray:
    """Camera-frame points (..., 3) of image coordinates (..., 2) at depths (...) (z-depth):
    the inverse of ``yodo.perception.cloud.project``."""
    uv, z = np.asarray(uv, np.float64), np.asarray(depth, np.float64)
    return np.stack([(uv[..., 0] - K.cx) / K.fx * z, (uv[..., 1] - K.cy) / K.fy * z, z], -1)


def count_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))
