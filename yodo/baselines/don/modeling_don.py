"""DON's descriptor net at a CPU size: the baselines' crop trunk (``yodo.baselines.crop_net``)
back up to the crop's full resolution and a 1x1 head to ``descriptor_dim`` channels, so every
crop pixel gets a descriptor. Dense Object Nets uses a ResNet-34 at stride 8 upsampled to the
image; on 64 px crops of one object the trunk here sees the whole object at every pixel.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from yodo.baselines.crop_net import CropTrunk, net_input, reference_depth
from yodo.baselines.don.configuration_don import DonNetConfig


class DescriptorNet(CropTrunk):
    def __init__(self, cfg: DonNetConfig):
        super().__init__(cfg.widths, 1)
        self.head = nn.Conv2d(self.out_channels, cfg.descriptor_dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) -> (B, D, S, S)."""
        return self.head(self.features(x))


def descriptor_input(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, cfg: DonNetConfig) -> torch.Tensor:
    return net_input(gray, depth, mask, reference_depth(depth, mask), cfg.depth_scale_m,
                     use_depth=cfg.input == "gray_depth")
