"""Receptacles built from geometric primitives, as in the paper (Sec. V-A).

- Gear shafts: a base disk and a shaft whose diameter is the gear's bore minus the diametral
  clearance. The gear's bore polygon is circumscribed about the bore circle and the shaft polygon
  inscribed in the shaft circle, so the collision gap is never below the nominal clearance and
  equals it where a shaft vertex faces a bore edge.
- Battery-standing platform: a short cylinder a little wider than the cell.
- Battery-assembly tray: floor plus four walls, inner length = cell length + the seated length of
  a 16 mm spring mounted on one inner end wall, which the cell must compress to half or less.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yodo.errors import require
from yodo.geometry.polygon import rectangle, regular_polygon
from yodo.geometry.solid import Slab

MM = 1e-3


@dataclass
class ReceptacleConfig:
    shaft_clearances_mm: tuple[float, ...] = (0.1, 0.5, 5.0)
    # Where bore - 5 mm would leave a shaft thinner than this, the loose clearance drops to 3 mm.
    loose_fallback_clearance_mm: float = 3.0
    min_shaft_diameter_mm: float = 3.0
    # PhysX keeps at most 255 hull triangles (a prism of <= 64 sides); 32 sides make the SAT
    # contacts of a gear sliding on its shaft twice as cheap as 64 and keep the clearance exact.
    shaft_segments: int = 32
    shaft_base_diameter_mm: float = 50.0
    shaft_base_height_mm: float = 5.0
    shaft_protrusion_mm: float = 10.0  # shaft length above the gear's full height
    platform_margin_mm: float = 6.0  # platform diameter = cell diameter + margin
    platform_height_mm: float = 15.0
    tray_wall_mm: float = 3.0
    tray_floor_mm: float = 3.0
    tray_side_clearance_mm: float = 1.5  # inner width = cell diameter + this
    # Wall height above the floor / cell diameter. Below the cell's equator (0.5), so a parallel
    # gripper can hold the cell at its equator with its fingertips still above the walls, as
    # with an open battery holder; the walls still box the cell in sideways.
    tray_wall_height_ratio: float = 0.4
    spring_free_length_mm: float = 16.0
    spring_seated_length_mm: float = 7.5
    spring_outer_diameter_ratio: float = 0.6  # / cell diameter
    spring_wire_diameter_mm: float = 0.8
    spring_rate_n_per_mm: float = 0.3


def validate(c: ReceptacleConfig, prefix: str = "receptacles") -> None:
    k = lambda name: f"{prefix}.{name}"  # noqa: E731
    require(len(c.shaft_clearances_mm) > 0, k("shaft_clearances_mm"), "needs at least one clearance")
    for i, cl in enumerate(c.shaft_clearances_mm):
        require(cl > 0, f"{k('shaft_clearances_mm')}[{i}]", f"must be > 0, got {cl}")
    require(c.min_shaft_diameter_mm > 0, k("min_shaft_diameter_mm"), "must be > 0")
    require(16 <= c.shaft_segments <= 64, k("shaft_segments"), "must be in [16, 64] (PhysX hull limit)")
    require(c.spring_free_length_mm > 0, k("spring_free_length_mm"), "must be > 0")
    require(0 < c.spring_seated_length_mm <= c.spring_free_length_mm / 2, k("spring_seated_length_mm"),
            f"the cell must compress the spring to half its free length or less: need "
            f"0 < seated <= {c.spring_free_length_mm / 2}, got {c.spring_seated_length_mm}")
    require(c.tray_side_clearance_mm > 0, k("tray_side_clearance_mm"), "must be > 0")
    require(0.2 <= c.tray_wall_height_ratio <= 1.5, k("tray_wall_height_ratio"), "must be in [0.2, 1.5]")


def shaft_clearance_mm(bore_diameter_mm: float, nominal_mm: float, c: ReceptacleConfig) -> float:
    """The clearance actually used for a nominal one: the paper's 3 mm fallback for small bores."""
    if bore_diameter_mm - nominal_mm >= c.min_shaft_diameter_mm:
        return nominal_mm
    if nominal_mm > c.loose_fallback_clearance_mm and \
            bore_diameter_mm - c.loose_fallback_clearance_mm >= c.min_shaft_diameter_mm:
        return c.loose_fallback_clearance_mm
    raise ValueError(f"bore {bore_diameter_mm} mm is too small for a {nominal_mm} mm clearance")


def shaft_slabs(bore_diameter_mm: float, clearance_mm: float, gear_height_mm: float,
                c: ReceptacleConfig) -> list[Slab]:
    shaft_r = (bore_diameter_mm - clearance_mm) / 2 * MM
    base_h = c.shaft_base_height_mm * MM
    top = base_h + (gear_height_mm + c.shaft_protrusion_mm) * MM
    return [
        Slab(0.0, base_h, regular_polygon(c.shaft_base_diameter_mm / 2 * MM, c.shaft_segments)),
        Slab(base_h, top, regular_polygon(shaft_r, c.shaft_segments)),
    ]


def platform_slabs(cell_diameter_mm: float, c: ReceptacleConfig) -> list[Slab]:
    r = (cell_diameter_mm + c.platform_margin_mm) / 2 * MM
    return [Slab(0.0, c.platform_height_mm * MM, regular_polygon(r, c.shaft_segments))]


def tray_dimensions_mm(cell_diameter_mm: float, cell_length_mm: float, c: ReceptacleConfig) -> dict:
    return {
        "inner_length_mm": cell_length_mm + c.spring_seated_length_mm,
        "inner_width_mm": cell_diameter_mm + c.tray_side_clearance_mm,
        "wall_height_mm": round(c.tray_wall_height_ratio * cell_diameter_mm * 2) / 2,
        "wall_thickness_mm": c.tray_wall_mm,
        "floor_thickness_mm": c.tray_floor_mm,
    }


def tray_slabs(dims: dict) -> list[Slab]:
    L, W = dims["inner_length_mm"] * MM, dims["inner_width_mm"] * MM
    t, f, h = dims["wall_thickness_mm"] * MM, dims["floor_thickness_mm"] * MM, dims["wall_height_mm"] * MM
    outer = rectangle(L + 2 * t, W + 2 * t)
    return [Slab(0.0, f, outer), Slab(f, f + h, outer, (rectangle(L, W),))]


def spring_spec(cell_diameter_mm: float, dims: dict, c: ReceptacleConfig) -> dict:
    """The spring on the tray's -x inner end wall, in the tray frame (metres). Physics in yodo.sim."""
    return {
        "free_length_m": c.spring_free_length_mm * MM,
        "seated_length_m": c.spring_seated_length_mm * MM,
        "outer_diameter_m": c.spring_outer_diameter_ratio * cell_diameter_mm * MM,
        "wire_diameter_m": c.spring_wire_diameter_mm * MM,
        "rate_n_per_m": c.spring_rate_n_per_mm * 1e3,
        "anchor_m": [-dims["inner_length_mm"] / 2 * MM, 0.0,
                     (dims["floor_thickness_mm"] + cell_diameter_mm / 2) * MM],
        "axis": [1.0, 0.0, 0.0],
    }


def task_frame(kind: str, params: dict) -> np.ndarray:
    """receptacle_T_task: the frame of a receptacle in which the task's contact geometry is the
    same for every size of it, so that a demo's poses carry from its receptacle to another's.
    A shaft and a platform are centred on their axis already (identity). A tray is centred on
    its floor, and its length follows its cell's: its task happens at its spring, so the frame
    sits at the spring's mount on the end wall, on the spring's axis (which stands a cell's
    radius above the floor), axes the tray's."""
    T = np.eye(4)
    if kind == "battery_tray":
        T[:3, 3] = params["spring"]["anchor_m"]
    return T


def spring_at_rest(spring: dict):
    """The spring as its CAD model has it, unloaded: a cylinder of its outer diameter from its
    mount along its axis for its free length (a trimesh, tray frame). An object pressing it is
    inside this volume."""
    import trimesh

    axis = np.asarray(spring["axis"], np.float64)
    T = trimesh.geometry.align_vectors([0, 0, 1], axis)
    T[:3, 3] = np.asarray(spring["anchor_m"]) + axis * spring["free_length_m"] / 2
    return trimesh.creation.cylinder(radius=spring["outer_diameter_m"] / 2,
                                     height=spring["free_length_m"], sections=32, transform=T)
