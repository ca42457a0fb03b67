"""Procedural cylindrical cells at real dimensions.

A cell is a stack of coaxial prisms: an optional wrap step at both ends (the shrink sleeve stops
short of the end caps, exposing a can of slightly smaller radius), the wrapped body, and the
positive terminal nub. The negative end is flat. The object frame has z along the cell axis and
the origin at the centre of the negative end face, which is the face the battery stands on.
"""

from __future__ import annotations

from dataclasses import dataclass

from yodo.errors import require
from yodo.geometry.polygon import regular_polygon
from yodo.geometry.solid import Slab

MM = 1e-3


@dataclass
class BatteryParams:
    diameter_mm: float = 14.5
    length_mm: float = 50.5  # overall, nub included (as datasheets quote it)
    nub_diameter_mm: float = 5.5
    nub_height_mm: float = 1.0
    wrap_step_mm: float = 0.0  # radial depth of the step; 0: no step
    wrap_step_length_mm: float = 0.0  # axial length of the exposed can at each end
    segments: int = 64


GRIPPER_STROKE_MM = 50.0


def validate(p: BatteryParams, prefix: str = "battery") -> None:
    k = lambda name: f"{prefix}.{name}"  # noqa: E731
    require(4.0 <= p.diameter_mm <= GRIPPER_STROKE_MM - 4.0, k("diameter_mm"),
            f"must be in [4, {GRIPPER_STROKE_MM - 4.0:.0f}] mm to fit the gripper, got {p.diameter_mm}")
    require(p.length_mm >= 10.0, k("length_mm"), f"must be >= 10 mm, got {p.length_mm}")
    require(p.length_mm <= 120.0, k("length_mm"), f"must be <= 120 mm, got {p.length_mm}")
    require(0 <= p.nub_height_mm <= 0.2 * p.length_mm, k("nub_height_mm"),
            f"must be in [0, 20% of length], got {p.nub_height_mm}")
    if p.nub_height_mm > 0:
        require(0 < p.nub_diameter_mm < p.diameter_mm - 1.0, k("nub_diameter_mm"),
                f"must be in (0, diameter - 1 mm), got {p.nub_diameter_mm}")
    require(0 <= p.wrap_step_mm < 0.1 * p.diameter_mm, k("wrap_step_mm"),
            f"must be in [0, 10% of diameter), got {p.wrap_step_mm}")
    body = p.length_mm - p.nub_height_mm
    if p.wrap_step_mm > 0:
        require(0 < p.wrap_step_length_mm < 0.25 * body, k("wrap_step_length_mm"),
                f"must be in (0, 25% of the body length), got {p.wrap_step_length_mm}")
    require(16 <= p.segments <= 64, k("segments"),
            f"must be in [16, 64] (PhysX keeps at most 255 hull triangles), got {p.segments}")


def slabs(p: BatteryParams) -> list[Slab]:
    validate(p)
    r = p.diameter_mm / 2 * MM
    body_top = (p.length_mm - p.nub_height_mm) * MM
    disk = lambda radius: regular_polygon(radius, p.segments)  # noqa: E731
    out = []
    if p.wrap_step_mm > 0:
        e = p.wrap_step_length_mm * MM
        can = disk(r - p.wrap_step_mm * MM)
        out += [Slab(0.0, e, can), Slab(e, body_top - e, disk(r)), Slab(body_top - e, body_top, can)]
    else:
        out.append(Slab(0.0, body_top, disk(r)))
    if p.nub_height_mm > 0:
        out.append(Slab(body_top, p.length_mm * MM, disk(p.nub_diameter_mm / 2 * MM)))
    return out


def sample(rng) -> BatteryParams:
    """A random valid cell for the seeded generator, spanning AAAA to D-like proportions."""
    for _ in range(1000):
        d = round(float(rng.uniform(8.0, 34.0)), 1)
        length = round(float(rng.uniform(max(25.0, 1.3 * d), 75.0)), 1)
        p = BatteryParams(diameter_mm=d, length_mm=length,
                          nub_diameter_mm=round(float(rng.uniform(0.3, 0.5)) * d, 1),
                          nub_height_mm=round(float(rng.uniform(0.4, 1.6)), 1))
        if rng.random() < 0.6:
            p.wrap_step_mm = round(float(rng.uniform(0.1, 0.25)), 2)
            p.wrap_step_length_mm = round(float(rng.uniform(0.8, 2.0)), 1)
        try:
            validate(p)
        except Exception:
            continue
        return p
    raise RuntimeError("battery sampler found no valid cell in 1000 draws")
