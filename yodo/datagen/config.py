"""Structured config of the ``datagen`` stage (paper appendix: domain-randomised drops)."""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import require
from yodo.sim.camera import CameraConfig
from yodo.sim.camera import validate as validate_camera


@dataclass
class DatagenConfig:
    # The category group (conf/category/*.yaml): `category=gear` selects it, as for `assets`.
    category: CategoryConfig = field(default_factory=CategoryConfig)
    assets_dir: str = MISSING  # the `assets` rule's output for this category
    out_dir: str = MISSING
    split: str = "train"  # train instances only for training data; "test" makes evaluation scenes
    samples: int = 2000
    shard_size: int = 250
    workers: int = 2
    seed: int = 0
    points_per_sample: int = 1024
    min_points: int = 64  # views showing fewer object pixels are redrawn
    # Random non-uniform scaling, radial (x = y) and axial (z) separately so that the category's
    # symmetry about z still holds for the scaled instance.
    scale_radial: tuple[float, float] = (0.8, 1.25)
    scale_axial: tuple[float, float] = (0.8, 1.25)
    gravity: tuple[float, float] = (7.0, 12.0)  # m/s^2, downwards
    friction: tuple[float, float] = (0.2, 1.0)
    restitution: tuple[float, float] = (0.0, 0.3)
    table_height_m: tuple[float, float] = (0.0, 0.1)
    drop_height_m: tuple[float, float] = (0.02, 0.12)  # lowest point above the table at release
    drop_xy_m: float = 0.05  # release point jitter about the table centre
    timestep_s: float = 0.002
    settle_max_s: float = 2.0
    missing_rate_max: float = 0.4  # depth-missing corruption rate ~ U(0, this)
    # The cell's camera looks at the table centre (0.5, 0, h) from about 0.8 m; each sample
    # jitters the viewpoint around it.
    camera_eye_m: tuple[float, float, float] = (0.5, -0.55, 0.6)
    camera_target_m: tuple[float, float, float] = (0.5, 0.0, 0.0)
    eye_jitter_m: float = 0.12
    target_jitter_m: float = 0.03
    camera: CameraConfig = field(default_factory=CameraConfig)


def _range(cfg, name, lo=None, hi=None):
    a, b = getattr(cfg, name)
    require(a <= b, name, f"needs low <= high, got {list(getattr(cfg, name))}")
    if lo is not None:
        require(a >= lo, name, f"must be >= {lo}, got {a}")
    if hi is not None:
        require(b <= hi, name, f"must be <= {hi}, got {b}")


def validate(cfg: DatagenConfig) -> None:
    from yodo.assets.categories import get

    get(cfg.category.name)
    require(cfg.split in ("train", "test"), "split", f"must be 'train' or 'test', got {cfg.split!r}")
    require(cfg.samples > 0, "samples", f"must be > 0, got {cfg.samples}")
    require(cfg.shard_size > 0, "shard_size", f"must be > 0, got {cfg.shard_size}")
    require(cfg.workers >= 1, "workers", f"must be >= 1, got {cfg.workers}")
    require(cfg.points_per_sample >= 16, "points_per_sample", f"must be >= 16, got {cfg.points_per_sample}")
    require(cfg.min_points >= 8, "min_points", f"must be >= 8, got {cfg.min_points}")
    _range(cfg, "scale_radial", 0.1, 10.0)
    _range(cfg, "scale_axial", 0.1, 10.0)
    _range(cfg, "gravity", 0.1, 100.0)
    _range(cfg, "friction", 0.0, 5.0)
    _range(cfg, "restitution", 0.0, 1.0)
    _range(cfg, "table_height_m", -1.0, 1.0)
    _range(cfg, "drop_height_m", 0.0, 1.0)
    require(0.0 < cfg.timestep_s <= 0.01, "timestep_s", f"must be in (0, 0.01], got {cfg.timestep_s}")
    require(cfg.settle_max_s > 0, "settle_max_s", "must be > 0")
    require(0.0 <= cfg.missing_rate_max < 1.0, "missing_rate_max", f"must be in [0, 1), got {cfg.missing_rate_max}")
    validate_camera(cfg.camera, "camera")
