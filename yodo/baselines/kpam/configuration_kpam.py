"""Structured configs of the kPAM keypoint net (``kpam`` group, one profile per
``conf/kpam_net/<profile>.yaml``: smoke / cpu / paper) and of the ``train-kpam`` stage.

``variant`` is the method: ``kpam`` regresses each keypoint's pixel and depth (integral heatmap
regression, Sun et al. 2018, as kPAM does); ``kpam2`` adds each keypoint's orientation (a unit
axis) as a third head (kPAM 2.0). ``KpamNetConfig`` is stored inside every checkpoint, so
detection rebuilds the exact net.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import dataclass_from_dict, require, require_optimiser, require_positive_ints

VARIANTS = ("kpam", "kpam2")
DEVICES = ("cpu", "cuda")


@dataclass
class KpamNetConfig:
    profile: str = "cpu"  # informative: the conf/kpam_net/<profile>.yaml it came from
    # --- network: a small encoder-decoder over the crop (gray, depth, mask) ---
    widths: list[int] = field(default_factory=lambda: [16, 32, 64, 96])  # per stage; each halves
    heatmap_stride: int = 2  # heatmaps at crop_size / stride (the decoder stops there)
    # --- input ---
    depth_scale_m: float = 0.03  # depth channel: (d - the object's median depth) / this
    # --- optimisation ---
    epochs: int = 30
    batch_size: int = 32
    lr: float = 2e-3
    lr_milestones: list[float] = field(default_factory=lambda: [0.6, 0.85])
    lr_gamma: float = 0.2
    weight_decay: float = 1e-5
    val_fraction: float = 0.05
    lambda_uv: float = 1.0  # L1 on the pixel, in crop pixels
    lambda_depth: float = 1.0  # L1 on the depth, in mm
    lambda_axis: float = 10.0  # 1 - cos of the axis (kpam2)
    # --- augmentation (per sample, per step): the crop box as the segmentation may draw it ---
    augment_shift: float = 0.08  # box centre shift, a fraction of its side, per axis
    augment_scale: float = 0.12  # box side x U(1 - this, 1 + this)
    augment_gray: float = 0.25  # gray x U(1 - this, 1 + this), + U(-this/2, this/2) * 255
    augment_mask_drop: float = 0.1  # mask pixels dropped at random (a segmentation's ragged edge)
    # --- runtime ---
    device: str = "cpu"
    num_threads: int = 1


@dataclass
class TrainKpamConfig:
    category: CategoryConfig = field(default_factory=CategoryConfig)
    variant: str = "kpam"  # kpam | kpam2
    kpam_net: KpamNetConfig = field(default_factory=KpamNetConfig)
    seed: int = 0
    data_dir: str = MISSING  # the baseline_data shards (rule baseline_data)
    out_dir: str = MISSING  # model.pt and train_log.json go here
    progress: bool = True


def validate_net(n: KpamNetConfig, prefix: str = "kpam_net") -> None:
    def k(name: str) -> str:
        return f"{prefix}.{name}"

    require_positive_ints(n.widths, k("widths"))
    require(n.heatmap_stride in (1, 2, 4) and n.heatmap_stride < 2 ** len(n.widths), k("heatmap_stride"),
            f"must be 1, 2 or 4 and below the encoder's depth, got {n.heatmap_stride}")
    require(n.depth_scale_m > 0, k("depth_scale_m"), f"must be > 0, got {n.depth_scale_m}")
    require(n.epochs >= 1, k("epochs"), f"must be >= 1, got {n.epochs}")
    require(n.batch_size >= 2, k("batch_size"), f"must be >= 2 (BatchNorm), got {n.batch_size}")
    require_optimiser(n, k, DEVICES)
    require(0.0 <= n.val_fraction < 0.5, k("val_fraction"), f"must be in [0, 0.5), got {n.val_fraction}")
    for name in ("lambda_uv", "lambda_depth", "lambda_axis"):
        require(getattr(n, name) >= 0, k(name), f"must be >= 0, got {getattr(n, name)}")
    require(0.0 <= n.augment_shift < 0.5, k("augment_shift"), f"must be in [0, 0.5), got {n.augment_shift}")
    require(0.0 <= n.augment_scale < 0.5, k("augment_scale"), f"must be in [0, 0.5), got {n.augment_scale}")
    require(0.0 <= n.augment_gray < 1.0, k("augment_gray"), f"must be in [0, 1), got {n.augment_gray}")
    require(0.0 <= n.augment_mask_drop < 1.0, k("augment_mask_drop"),
            f"must be in [0, 1), got {n.augment_mask_drop}")


def validate(cfg: TrainKpamConfig) -> None:
    from yodo.assets import categories

    categories.get(cfg.category.name)
    require(cfg.variant in VARIANTS, "variant", f"must be one of {', '.join(VARIANTS)}, got {cfg.variant!r}")
    validate_net(cfg.kpam_net)
    require(bool(cfg.data_dir), "data_dir", "must be set")
    require(bool(cfg.out_dir), "out_dir", "must be set")


def net_from_dict(d: dict) -> KpamNetConfig:
    """Rebuild a KpamNetConfig from a checkpoint's dict (unknown keys -> ConfigError)."""
    return dataclass_from_dict(KpamNetConfig, d, "kPAM net")
