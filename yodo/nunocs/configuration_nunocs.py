"""Structured configs of the NUNOCS Net (`nunocs` group) and the ``train-nunocs`` stage.

``NunocsConfig`` is the network + training recipe; one profile per ``conf/nunocs/<profile>.yaml``
(smoke / cpu / paper). It is stored inside every checkpoint, so inference rebuilds the exact net.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import dataclass_from_dict, require, require_positive_ints

HEADS = ("bins", "regression")
NORMS = ("batch", "none")
REGRESSION_LOSSES = ("l1", "l2")
POINT_REDUCTIONS = ("sum", "mean")
DECODES = ("argmax", "expectation", "window")
DEVICES = ("cpu", "cuda")
FIT_SCALES = ("umeyama", "symmetric")


@dataclass
class NunocsConfig:
    profile: str = "cpu"  # informative: the conf/nunocs/<profile>.yaml it came from
    # --- network (PointNet segmentation net + scale branch) ---
    head: str = "bins"  # "bins": 3 x `bins` classification (the paper); "regression": xyz regression
    bins: int = 100
    point_widths: list[int] = field(default_factory=lambda: [64, 128, 1024])  # shared per-point MLP
    head_widths: list[int] = field(default_factory=lambda: [512, 256, 128])  # segmentation head
    scale_widths: list[int] = field(default_factory=lambda: [256, 128])  # scale branch on the global feature
    norm: str = "batch"  # "batch" (PointNet's BatchNorm) | "none"
    # Input normalisation (inside the net): centre the cloud at its mean, then, if true, divide by a
    # robust radius (the median distance of the points to the mean). Both only affect the net's
    # input: the pose is fitted to the raw camera-frame points, so nothing has to be undone.
    normalize_radius: bool = True
    # --- data ---
    points: int = 1024  # points per cloud fed to the net (subsampled / resampled from the shard)
    num_samples: int = 100000  # samples used for training (the first ones in shard order); 0 = all
    val_fraction: float = 0.02  # held out from the end of the used samples, for a per-epoch val loss
    shuffle_window: int = 64  # shards mixed at once by the shuffler (>= #shards: a full shuffle)
    # --- optimisation (the paper: Adam, lr 0.01 x0.1 at epochs 50 and 80 of 100, batch 50) ---
    epochs: int = 100
    batch_size: int = 50
    lr: float = 0.01
    lr_milestones: list[float] = field(default_factory=lambda: [0.5, 0.8])  # fractions of `epochs`
    lr_gamma: float = 0.1
    weight_decay: float = 0.0
    # After the last epoch, BatchNorm running stats are recomputed as exact averages over this many
    # (augmented) training batches, weights frozen: the stats left by momentum lag the weights.
    bn_recalibration_batches: int = 20
    lambda_nunocs: float = 1.0
    lambda_scale: float = 1.0
    symmetric_loss: bool = True  # min over the category's symmetry group; false: identity only
    point_reduction: str = "sum"  # L_NUNOCS over points and axes: "sum" (the paper) | "mean"
    regression_loss: str = "l1"  # for head=regression: "l1" | "l2" coordinate loss
    # --- augmentation (per sample, per epoch): random rotation and translation of the cloud ---
    augment_rotation_deg: float = 15.0  # a rotation about a random axis by U(0, this) degrees
    augment_translation_m: float = 0.02  # a translation U(-this, this) per axis
    # --- runtime ---
    device: str = "cpu"  # "cpu" | "cuda"
    num_threads: int = 2  # torch CPU threads in training
    # --- inference ---
    decode: str = "window"  # bins -> P_C: "argmax" | "expectation" | "window" (expectation near argmax)
    decode_window: int = 3  # half-width in bins of the "window" decode
    # Inference subsamples larger clouds to this many points (deterministic); 0 = `points`, the
    # training size: on datagen gear views a 256-point cpu-profile net gave a median axis error of
    # 5.1 deg at 256 points and 7.3 deg at all 1024.
    max_points: int = 0
    min_points: int = 10  # fewer finite points than this -> NunocsInputError
    # The 7D fit's scale: "umeyama" (least squares, the paper) or "symmetric" (Horn's
    # sqrt(var(observed) / var(s * (P_C - 0.5))), same rotation). Noisy per-point predictions shrink
    # the least-squares scale: on datagen gear views after a short cpu-profile run, the median
    # extents came out x0.79 with "umeyama" and x1.01 with "symmetric".
    fit_scale: str = "symmetric"
    # One up/down decision per cloud instead of one per point (infer.py, step 4). On the battery
    # test views of a 256-point cpu-profile net the median axis error, sign ignored, fell from 10.2 to
    # 2.5 deg (gear: 3.8 to 2.6).
    consistent_axis: bool = True
    # --- polarity: which end is up, a second stage on the cloud in the fitted box frame (polarity.py) ---
    polarity: bool = True  # false: the ablation, the up/down decision of consistent_axis alone
    polarity_widths: list[int] = field(default_factory=lambda: [64, 128, 256])
    polarity_points: int = 1024  # points per cloud it sees (the whole datagen view)
    polarity_end_points: int = 128  # of which it draws this many near each end of the box
    polarity_epochs: int = 4
    polarity_lr: float = 0.001
    # Training boxes are the true ones with errors of the fit's size (a rotation about a random
    # axis of U(0, deg), a shift of this RMS length, an extent error of this RMS percentage).
    polarity_perturb_deg: float = 4.0
    polarity_perturb_m: float = 0.003
    polarity_perturb_extent_pct: float = 3.0


@dataclass
class TrainNunocsConfig:
    category: CategoryConfig = field(default_factory=CategoryConfig)
    nunocs: NunocsConfig = field(default_factory=NunocsConfig)
    seed: int = 0
    data_dir: str = MISSING  # the datagen shards + manifest.json
    assets_dir: str = MISSING  # the assets manifest: which instances are flip-symmetric (symmetry.flip)
    out_dir: str = MISSING  # model.pt and train_log.json go here
    progress: bool = True  # a rich progress bar on stderr (per-epoch lines are always printed)


def validate_nunocs(n: NunocsConfig, prefix: str = "nunocs") -> None:
    def k(name: str) -> str:
        return f"{prefix}.{name}" if prefix else name

    require(n.head in HEADS, k("head"), f"must be one of {', '.join(HEADS)}, got {n.head!r}")
    require(2 <= n.bins <= 10000, k("bins"), f"must be in [2, 10000], got {n.bins}")
    require_positive_ints(n.point_widths, k("point_widths"))
    require_positive_ints(n.head_widths, k("head_widths"))
    require_positive_ints(n.scale_widths, k("scale_widths"))
    require(n.norm in NORMS, k("norm"), f"must be one of {', '.join(NORMS)}, got {n.norm!r}")
    require(n.points >= 16, k("points"), f"must be >= 16, got {n.points}")
    require(n.num_samples >= 0, k("num_samples"), f"must be >= 0 (0 = all), got {n.num_samples}")
    require(0.0 <= n.val_fraction < 0.5, k("val_fraction"), f"must be in [0, 0.5), got {n.val_fraction}")
    require(n.shuffle_window >= 1, k("shuffle_window"), f"must be >= 1, got {n.shuffle_window}")
    require(n.epochs >= 1, k("epochs"), f"must be >= 1, got {n.epochs}")
    require(n.batch_size >= 1, k("batch_size"), f"must be >= 1, got {n.batch_size}")
    require(n.lr > 0, k("lr"), f"must be > 0, got {n.lr}")
    require(all(0.0 < m <= 1.0 for m in n.lr_milestones) and list(n.lr_milestones) == sorted(n.lr_milestones),
            k("lr_milestones"), f"must be increasing fractions in (0, 1], got {list(n.lr_milestones)}")
    require(0.0 < n.lr_gamma <= 1.0, k("lr_gamma"), f"must be in (0, 1], got {n.lr_gamma}")
    require(n.bn_recalibration_batches >= 0, k("bn_recalibration_batches"),
            f"must be >= 0, got {n.bn_recalibration_batches}")
    require(n.weight_decay >= 0, k("weight_decay"), f"must be >= 0, got {n.weight_decay}")
    require(n.lambda_nunocs >= 0, k("lambda_nunocs"), f"must be >= 0, got {n.lambda_nunocs}")
    require(n.lambda_scale >= 0, k("lambda_scale"), f"must be >= 0, got {n.lambda_scale}")
    require(n.lambda_nunocs + n.lambda_scale > 0, k("lambda_nunocs"), "lambda_nunocs + lambda_scale must be > 0")
    require(n.point_reduction in POINT_REDUCTIONS, k("point_reduction"),
            f"must be one of {', '.join(POINT_REDUCTIONS)}, got {n.point_reduction!r}")
    require(n.regression_loss in REGRESSION_LOSSES, k("regression_loss"),
            f"must be one of {', '.join(REGRESSION_LOSSES)}, got {n.regression_loss!r}")
    require(0.0 <= n.augment_rotation_deg <= 180.0, k("augment_rotation_deg"),
            f"must be in [0, 180], got {n.augment_rotation_deg}")
    require(n.augment_translation_m >= 0, k("augment_translation_m"), f"must be >= 0, got {n.augment_translation_m}")
    require(n.device in DEVICES, k("device"), f"must be one of {', '.join(DEVICES)}, got {n.device!r}")
    require(n.num_threads >= 1, k("num_threads"), f"must be >= 1, got {n.num_threads}")
    require(n.decode in DECODES, k("decode"), f"must be one of {', '.join(DECODES)}, got {n.decode!r}")
    require(n.decode_window >= 1, k("decode_window"), f"must be >= 1, got {n.decode_window}")
    require(n.fit_scale in FIT_SCALES, k("fit_scale"), f"must be one of {', '.join(FIT_SCALES)}, got {n.fit_scale!r}")
    require(n.max_points == 0 or n.max_points >= 16, k("max_points"), f"must be 0 or >= 16, got {n.max_points}")
    require_positive_ints(n.polarity_widths, k("polarity_widths"))
    require(n.polarity_points >= 16, k("polarity_points"), f"must be >= 16, got {n.polarity_points}")
    require(n.polarity_end_points >= 8, k("polarity_end_points"), f"must be >= 8, got {n.polarity_end_points}")
    require(n.polarity_epochs >= 1, k("polarity_epochs"), f"must be >= 1, got {n.polarity_epochs}")
    require(n.polarity_lr > 0, k("polarity_lr"), f"must be > 0, got {n.polarity_lr}")
    for name in ("polarity_perturb_deg", "polarity_perturb_m", "polarity_perturb_extent_pct"):
        require(getattr(n, name) >= 0, k(name), f"must be >= 0, got {getattr(n, name)}")
    require(n.min_points >= 3, k("min_points"), f"must be >= 3 (a similarity fit needs 3), got {n.min_points}")


def validate(cfg: TrainNunocsConfig) -> None:
    from yodo.assets import categories

    categories.get(cfg.category.name)  # unknown category -> ConfigError
    validate_nunocs(cfg.nunocs)
    require(bool(cfg.data_dir), "data_dir", "must be set")
    require(bool(cfg.assets_dir), "assets_dir", "must be set")
    require(bool(cfg.out_dir), "out_dir", "must be set")
    # nunocs.device=cuda without a CUDA device is refused when training starts (train._device), so
    # the paper profile still composes on a CPU-only machine.


def nunocs_from_dict(d: dict) -> NunocsConfig:
    """Rebuild a NunocsConfig from a checkpoint's dict (unknown keys -> ConfigError)."""
    return dataclass_from_dict(NunocsConfig, d, "NUNOCS")
