"""Structured configs of DON's descriptor net (``don_net`` group, one profile per
``conf/don_net/<profile>.yaml``: smoke / cpu / paper) and of the ``train-don`` stage.

``DonNetConfig`` is stored inside every checkpoint, so matching rebuilds the exact net.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import dataclass_from_dict, require, require_optimiser, require_positive_ints

INPUTS = ("gray_depth", "gray")
DEVICES = ("cpu", "cuda")


@dataclass
class DonNetConfig:
    profile: str = "cpu"  # informative: the conf/don_net/<profile>.yaml it came from
    # --- network: a fully convolutional encoder-decoder, a descriptor per crop pixel ---
    widths: list[int] = field(default_factory=lambda: [16, 32, 64, 96])
    descriptor_dim: int = 3  # DON's default D
    input: str = "gray_depth"  # gray_depth | gray (DON's RGB-only input, in gray)
    depth_scale_m: float = 0.03  # depth channel: (d - the object's median depth) / this
    # --- the pixelwise contrastive loss ---
    margin: float = 0.5  # DON's non-match margin M
    matches_per_pair: int = 256
    nonmatches_per_match: int = 8  # DON samples 150 per match; on 64 px crops fewer are distinct
    # Pairs: two views of one placement (matched by reprojection through the known poses) or,
    # with this probability, two different training instances (matched through their shared
    # canonical frame, ``correspondence.canonical``).
    cross_instance_fraction: float = 0.5
    match_gap_m: float = 0.0015  # a reprojected point is seen in the other view where its pixel sees this near it
    cross_match_tol: float = 0.04  # canonical-coordinate distance of a cross-instance match
    nonmatch_min_dist: float = 0.15  # canonical distance below which a pair is not a non-match
    # --- optimisation ---
    steps: int = 5000
    batch_pairs: int = 8
    lr: float = 1e-3
    lr_milestones: list[float] = field(default_factory=lambda: [0.6, 0.85])
    lr_gamma: float = 0.2
    weight_decay: float = 1e-5
    augment_gray: float = 0.25  # gray x U(1 - this, 1 + this), + U(-this/2, this/2) * 255
    log_every: int = 100
    # --- runtime ---
    device: str = "cpu"
    num_threads: int = 1


@dataclass
class TrainDonConfig:
    category: CategoryConfig = field(default_factory=CategoryConfig)
    don_net: DonNetConfig = field(default_factory=DonNetConfig)
    seed: int = 0
    data_dir: str = MISSING  # the baseline_data shards (rule baseline_data)
    assets_dir: str = MISSING  # the category's assets (its instances' bounds and symmetry)
    out_dir: str = MISSING  # model.pt and train_log.json go here


def validate_net(n: DonNetConfig, prefix: str = "don_net") -> None:
    def k(name: str) -> str:
        return f"{prefix}.{name}"

    require_positive_ints(n.widths, k("widths"))
    require(n.descriptor_dim >= 1, k("descriptor_dim"), f"must be >= 1, got {n.descriptor_dim}")
    require(n.input in INPUTS, k("input"), f"must be one of {', '.join(INPUTS)}, got {n.input!r}")
    require(n.depth_scale_m > 0, k("depth_scale_m"), f"must be > 0, got {n.depth_scale_m}")
    require(n.margin > 0, k("margin"), f"must be > 0, got {n.margin}")
    require(n.matches_per_pair >= 1, k("matches_per_pair"), f"must be >= 1, got {n.matches_per_pair}")
    require(n.nonmatches_per_match >= 1, k("nonmatches_per_match"), f"must be >= 1, got {n.nonmatches_per_match}")
    require(0.0 <= n.cross_instance_fraction <= 1.0, k("cross_instance_fraction"),
            f"must be in [0, 1], got {n.cross_instance_fraction}")
    require(n.match_gap_m > 0, k("match_gap_m"), f"must be > 0, got {n.match_gap_m}")
    require(n.cross_match_tol > 0, k("cross_match_tol"), f"must be > 0, got {n.cross_match_tol}")
    require(n.nonmatch_min_dist > n.cross_match_tol, k("nonmatch_min_dist"),
            f"must be above cross_match_tol ({n.cross_match_tol}), got {n.nonmatch_min_dist}")
    require(n.steps >= 1, k("steps"), f"must be >= 1, got {n.steps}")
    require(n.batch_pairs >= 1, k("batch_pairs"), f"must be >= 1, got {n.batch_pairs}")
    require_optimiser(n, k, DEVICES)
    require(0.0 <= n.augment_gray < 1.0, k("augment_gray"), f"must be in [0, 1), got {n.augment_gray}")
    require(n.log_every >= 1, k("log_every"), f"must be >= 1, got {n.log_every}")


def validate(cfg: TrainDonConfig) -> None:
    from yodo.assets import categories

    categories.get(cfg.category.name)
    validate_net(cfg.don_net)
    for name in ("data_dir", "assets_dir", "out_dir"):
        require(bool(getattr(cfg, name)), name, "must be set")


def net_from_dict(d: dict) -> DonNetConfig:
    """Rebuild a DonNetConfig from a checkpoint's dict (unknown keys -> ConfigError)."""
    return dataclass_from_dict(DonNetConfig, d, "DON net")
