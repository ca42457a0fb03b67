"""kPAM's perception: the keypoints of the object in a frame, from the object's segment (the
policy's own segmentation, ``yodo.policy.observe``), its crop and the keypoint net.

Only ever gets a frame and a mask: no simulator import here (tests/test_import_boundary.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from yodo.baselines.crop import crop_box, take, to_image
from yodo.baselines.kpam.configuration_kpam import KpamNetConfig, net_from_dict
from yodo.baselines.crop_net import lift, read_checkpoint, reference_depth
from yodo.baselines.kpam.modeling_kpam import KeypointNet, integrate, net_input
from yodo.errors import YodoError
from yodo.perception.cloud import transform

RULE = "train_kpam"


@dataclass
class KeypointModel:
    net: KeypointNet
    cfg: KpamNetConfig
    category: str
    variant: str
    keypoints: tuple[str, ...]
    crop_size: int
    crop_margin: float
    crop_min_side_px: float
    path: Path | None = None

    def detect(self, frame, mask: np.ndarray) -> "Detection":
        return detect(self, frame, mask)


@dataclass
class Detection:
    names: tuple[str, ...]
    points_world: np.ndarray  # (K, 3)
    axes_world: np.ndarray | None  # (K, 3) unit, kPAM 2.0 only
    points_camera: np.ndarray  # (K, 3)
    uv: np.ndarray  # (K, 2) full-image pixel coordinates
    box: np.ndarray  # (3,) the crop box

    def point(self, name: str) -> np.ndarray:
        return self.points_world[self.names.index(name)]

    def axis(self, name: str) -> np.ndarray:
        if self.axes_world is None:
            raise YodoError("kPAM detects no keypoint orientations (kPAM 2.0 does)")
        return self.axes_world[self.names.index(name)]


def load_model(path: str | Path, *, category: str | None = None, variant: str | None = None) -> KeypointModel:
    """Load ``model.pt`` of train-kpam; missing/corrupt -> ArtifactError naming the rule, another
    category or variant than asked for -> YodoError."""
    path = Path(path)
    blob, net = read_checkpoint(path, "yodo-kpam", RULE, lambda b: KeypointNet(
        net_from_dict(b["config"]), len(b["keypoints"]), b["variant"] == "kpam2"))
    model = KeypointModel(net, net_from_dict(blob["config"]), str(blob["category"]), str(blob["variant"]),
                          tuple(blob["keypoints"]), int(blob["crop_size"]), float(blob["crop_margin"]),
                          float(blob["crop_min_side_px"]), path)
    if category is not None and model.category != category:
        raise YodoError(f"the keypoint model {path} is of category {model.category!r}, not {category!r}")
    if variant is not None and model.variant != variant:
        raise YodoError(f"the keypoint model {path} is of variant {model.variant!r}, not {variant!r}")
    return model


@torch.no_grad()
def detect(model: KeypointModel, frame, mask: np.ndarray) -> Detection:
    """The keypoints of the object whose segment is mask, in frame (gray, depth, intrinsics,
    world_T_camera)."""
    S = model.crop_size
    box = crop_box(mask, model.crop_margin, model.crop_min_side_px)
    c = take(frame.gray, frame.depth, mask, box, S)
    d_ref = reference_depth(c.depth[None], c.mask[None])
    res = integrate(model.net(net_input(c.gray[None], c.depth[None], c.mask[None], d_ref, model.cfg)), S)
    uv = to_image(res["uv"][0].numpy(), box, S)
    z = res["depth"][0].numpy() * model.cfg.depth_scale_m + d_ref[0]
    cam = lift(uv, z, frame.intrinsics)
    T = np.asarray(frame.world_T_camera, np.float64)
    axes = None
    if "axis" in res:
        axes = res["axis"][0].numpy().astype(np.float64) @ T[:3, :3].T
    return Detection(model.keypoints, transform(T, cam), axes, cam, uv, box)
