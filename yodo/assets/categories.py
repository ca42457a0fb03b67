"""The registry of object categories: how each one's instances and receptacles are built.

Adding a category means one module with a params dataclass, ``validate``, ``slabs`` and
``sample``, one entry here, and a ``conf/category/<name>.yaml`` with its train and test splits.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable

from yodo.assets import battery, gear
from yodo.assets import receptacles as rc
from yodo.errors import ConfigError
from yodo.geometry.solid import Slab


@dataclass(frozen=True)
class ReceptacleSpec:
    name: str
    kind: str  # "shaft" | "platform" | "battery_tray"
    slabs: list[Slab]
    params: dict
    nominal_clearance_mm: float | None = None


@dataclass(frozen=True)
class Category:
    name: str
    params_cls: type
    validate: Callable[[Any, str], None]
    slabs: Callable[[Any], list[Slab]]
    sample: Callable[[Any], Any]
    receptacles: Callable[[str, Any, rc.ReceptacleConfig], list[ReceptacleSpec]]


def _mm_tag(x: float) -> str:
    return f"{x:g}".replace(".", "p") + "mm"


def _gear_receptacles(instance: str, p: gear.GearParams, cfg: rc.ReceptacleConfig) -> list[ReceptacleSpec]:
    out = []
    height_mm = p.face_width_mm + p.hub_length_mm
    for nominal in cfg.shaft_clearances_mm:
        used = rc.shaft_clearance_mm(p.bore_diameter_mm, nominal, cfg)
        out.append(ReceptacleSpec(
            name=f"shaft_{instance}_{_mm_tag(nominal)}", kind="shaft",
            slabs=rc.shaft_slabs(p.bore_diameter_mm, used, height_mm, cfg),
            params={"nominal_clearance_mm": nominal, "shaft_diameter_mm": p.bore_diameter_mm - used,
                    "base_diameter_mm": cfg.shaft_base_diameter_mm,
                    "base_height_mm": cfg.shaft_base_height_mm,
                    "shaft_length_mm": height_mm + cfg.shaft_protrusion_mm},
            nominal_clearance_mm=used,
        ))
    return out


def _battery_receptacles(instance: str, p: battery.BatteryParams, cfg: rc.ReceptacleConfig) -> list[ReceptacleSpec]:
    dims = rc.tray_dimensions_mm(p.diameter_mm, p.length_mm, cfg)
    return [
        ReceptacleSpec(name=f"platform_{instance}", kind="platform",
                       slabs=rc.platform_slabs(p.diameter_mm, cfg),
                       params={"diameter_mm": p.diameter_mm + cfg.platform_margin_mm,
                               "height_mm": cfg.platform_height_mm}),
        ReceptacleSpec(name=f"tray_{instance}", kind="battery_tray", slabs=rc.tray_slabs(dims),
                       params={**dims, "spring": rc.spring_spec(p.diameter_mm, dims, cfg)}),
    ]


CATEGORIES: dict[str, Category] = {
    "gear": Category("gear", gear.GearParams, gear.validate, gear.slabs, gear.sample, _gear_receptacles),
    "battery": Category("battery", battery.BatteryParams, battery.validate, battery.slabs, battery.sample,
                        _battery_receptacles),
}


def get(name: str) -> Category:
    if name not in CATEGORIES:
        raise ConfigError("category", f"unknown category '{name}'; known categories: {', '.join(sorted(CATEGORIES))}")
    return CATEGORIES[name]


def params_from_dict(cat: Category, spec: dict, key: str):
    """Instance params from a config entry, rejecting unknown keys by name."""
    known = {f.name for f in fields(cat.params_cls)}
    for k in spec:
        if k not in known:
            raise ConfigError(f"{key}.{k}", f"unknown {cat.name} parameter; known: {', '.join(sorted(known))}")
    p = cat.params_cls(**spec)
    cat.validate(p, key)
    return p
