"""Structured (dataclass) config of the ``assets`` stage."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from yodo.assets.battery import BatteryParams
from yodo.assets.gear import GearParams
from yodo.assets.receptacles import ReceptacleConfig
from yodo.errors import require


@dataclass
class GeneratorConfig:
    """Seeded extra training instances, appended to the hand-made train split."""

    count: int = 0
    seed: int = 0


@dataclass
class CategoryConfig:
    name: str = MISSING
    # Instance entries: {name: ..., <params of the category>}. See conf/category/*.yaml.
    train: list[Any] = field(default_factory=list)
    test: list[Any] = field(default_factory=list)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    symmetry_step_deg: float = 5.0  # the paper: rotations about z in 5 degree steps


@dataclass
class AssetsConfig:
    category: CategoryConfig = field(default_factory=CategoryConfig)
    receptacles: ReceptacleConfig = field(default_factory=ReceptacleConfig)
    out_dir: str = MISSING
    # custom=true builds one instance from the `gear` or `battery` block below instead of the splits.
    custom: bool = False
    gear: GearParams = field(default_factory=GearParams)
    battery: BatteryParams = field(default_factory=BatteryParams)


def validate(cfg: AssetsConfig) -> None:
    from yodo.assets import battery, categories, gear, receptacles

    categories.get(cfg.category.name)
    require(cfg.category.generator.count >= 0, "category.generator.count", "must be >= 0")
    require(0 < cfg.category.symmetry_step_deg <= 360 and (360 / cfg.category.symmetry_step_deg).is_integer(),
            "category.symmetry_step_deg", f"must divide 360, got {cfg.category.symmetry_step_deg}")
    receptacles.validate(cfg.receptacles)
    gear.validate(cfg.gear, "gear")
    battery.validate(cfg.battery, "battery")
    from yodo.assets.build import instance_specs

    instance_specs(cfg, categories.get(cfg.category.name))  # validates every instance entry by key
