"""Procedural spur gears with an involute tooth profile.

Geometry follows standard full-depth involute gearing: pitch radius m*z/2, addendum m, dedendum
1.25 m. The flank between the base and the tip circle is the exact involute, sampled; below the
base circle the flank runs radially down to the root circle. The object frame has z along the
gear axis, the origin on the axis at the bottom face; a one-sided hub rises above the top face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yodo.errors import require
from yodo.geometry.polygon import regular_polygon, simplify_ring
from yodo.geometry.solid import Slab

MM = 1e-3


@dataclass
class GearParams:
    module_mm: float = 1.0
    teeth: int = 30
    face_width_mm: float = 8.0
    bore_diameter_mm: float = 8.0
    pressure_angle_deg: float = 20.0
    hub_diameter_mm: float = 0.0  # 0: no hub
    hub_length_mm: float = 0.0
    lightening_holes: int = 0  # 0: none
    lightening_hole_diameter_mm: float = 0.0
    bore_segments: int = 32
    flank_samples: int = 6


# Hand-E-like gripper: 50 mm stroke; leave 2 mm per finger so the gear can be grasped across.
GRIPPER_STROKE_MM = 50.0
GRIP_MARGIN_MM = 4.0
MIN_WALL_MM = 1.5


def pitch_radius_mm(p: GearParams) -> float:
    return p.module_mm * p.teeth / 2.0


def tip_radius_mm(p: GearParams) -> float:
    return pitch_radius_mm(p) + p.module_mm


def root_radius_mm(p: GearParams) -> float:
    return pitch_radius_mm(p) - 1.25 * p.module_mm


def rim_inner_radius_mm(p: GearParams) -> float:
    """Inner radius of the toothed rim: lightening holes and the hub stay inside it."""
    return root_radius_mm(p) - 2.0 * p.module_mm


def _inv(phi):
    return np.tan(phi) - phi


def _half_tooth_angle(p: GearParams, r_mm):
    """Angular half-thickness of a tooth at radius r (on or above the base circle)."""
    alpha = np.deg2rad(p.pressure_angle_deg)
    rb = pitch_radius_mm(p) * np.cos(alpha)
    phi = np.arccos(np.clip(rb / np.asarray(r_mm, dtype=float), -1.0, 1.0))
    return np.pi / (2 * p.teeth) + _inv(alpha) - _inv(phi)


def lightening_hole_centre_radius_mm(p: GearParams) -> float:
    inner = max(p.bore_diameter_mm / 2.0, p.hub_diameter_mm / 2.0) + MIN_WALL_MM
    return 0.5 * (inner + rim_inner_radius_mm(p))


def validate(p: GearParams, prefix: str = "gear") -> None:
    k = lambda name: f"{prefix}.{name}"  # noqa: E731
    require(p.module_mm > 0, k("module_mm"), f"must be > 0, got {p.module_mm}")
    require(p.teeth >= 8, k("teeth"), f"a spur gear needs at least 8 teeth, got {p.teeth}")
    require(p.teeth <= 200, k("teeth"), f"at most 200 teeth, got {p.teeth}")
    require(10.0 <= p.pressure_angle_deg <= 30.0, k("pressure_angle_deg"),
            f"must be in [10, 30] degrees, got {p.pressure_angle_deg}")
    require(p.face_width_mm >= 2.0, k("face_width_mm"), f"must be >= 2 mm, got {p.face_width_mm}")
    require(p.bore_diameter_mm > 0, k("bore_diameter_mm"), f"must be > 0, got {p.bore_diameter_mm}")
    rf = root_radius_mm(p)
    require(p.bore_diameter_mm / 2.0 + MIN_WALL_MM <= rf, k("bore_diameter_mm"),
            f"bore {p.bore_diameter_mm} mm leaves less than {MIN_WALL_MM} mm of wall below the root "
            f"circle (root diameter {2 * rf:.2f} mm)")
    tip_d = 2.0 * tip_radius_mm(p)
    require(tip_d <= GRIPPER_STROKE_MM - GRIP_MARGIN_MM, k("teeth"),
            f"tip diameter {tip_d:.1f} mm exceeds what a {GRIPPER_STROKE_MM:.0f} mm gripper stroke can "
            f"grasp ({GRIPPER_STROKE_MM - GRIP_MARGIN_MM:.0f} mm); lower module_mm or teeth")
    require(float(_half_tooth_angle(p, tip_radius_mm(p))) > 0, k("teeth"), "teeth are pointed at the tip")
    require(16 <= p.bore_segments <= 64, k("bore_segments"),
            f"must be in [16, 64] (PhysX keeps at most 255 hull triangles), got {p.bore_segments}")
    require(p.flank_samples >= 2, k("flank_samples"), f"must be >= 2, got {p.flank_samples}")
    if p.hub_diameter_mm > 0 or p.hub_length_mm > 0:
        require(p.hub_length_mm > 0, k("hub_length_mm"), "a hub needs hub_length_mm > 0")
        require(p.hub_diameter_mm >= p.bore_diameter_mm + 2 * MIN_WALL_MM, k("hub_diameter_mm"),
                f"must be >= bore + {2 * MIN_WALL_MM} mm wall, got {p.hub_diameter_mm}")
        require(p.hub_diameter_mm / 2.0 <= rim_inner_radius_mm(p), k("hub_diameter_mm"),
                f"hub reaches into the toothed rim (max diameter {2 * rim_inner_radius_mm(p):.2f} mm)")
    if p.lightening_holes:
        require(3 <= p.lightening_holes <= 12, k("lightening_holes"),
                f"must be 0 or in [3, 12], got {p.lightening_holes}")
        d = p.lightening_hole_diameter_mm
        require(d > 0, k("lightening_hole_diameter_mm"), "must be > 0 when lightening_holes > 0")
        inner = max(p.bore_diameter_mm / 2.0, p.hub_diameter_mm / 2.0) + MIN_WALL_MM
        web = rim_inner_radius_mm(p) - inner
        require(d <= web - 2 * MIN_WALL_MM, k("lightening_hole_diameter_mm"),
                f"{d} mm does not fit the {web:.2f} mm web between hub/bore and rim")
        rc = lightening_hole_centre_radius_mm(p)
        spacing = 2 * rc * np.sin(np.pi / p.lightening_holes)
        require(d <= spacing - MIN_WALL_MM, k("lightening_hole_diameter_mm"),
                f"{p.lightening_holes} holes of {d} mm overlap at radius {rc:.2f} mm")


def tooth_profile_mm(p: GearParams) -> np.ndarray:
    """The outer CCW boundary of the gear profile (teeth and root arcs), in mm."""
    alpha = np.deg2rad(p.pressure_angle_deg)
    rb = pitch_radius_mm(p) * np.cos(alpha)
    rf, ra = root_radius_mm(p), tip_radius_mm(p)
    r_start = max(rb, rf)
    radii = np.linspace(r_start, ra, p.flank_samples + 1)
    psi = _half_tooth_angle(p, radii)
    pitch = 2 * np.pi / p.teeth
    root_gap_samples = 3
    pts = []
    for k in range(p.teeth):
        c = k * pitch
        # Right flank, root to tip (angle c - psi), then left flank tip to root (angle c + psi).
        flank_r = list(radii)
        flank_a = list(c - psi)
        if rf < rb:
            flank_r = [rf] + flank_r
            flank_a = [c - psi[0]] + flank_a
        right = [(r * np.cos(a), r * np.sin(a)) for r, a in zip(flank_r, flank_a)]
        left = [(r * np.cos(2 * c - a), r * np.sin(2 * c - a)) for r, a in zip(flank_r, flank_a)][::-1]
        pts.extend(right)
        pts.extend(left)
        # Root arc to the next tooth (interior samples only).
        a0 = c + psi[0]
        a1 = c + pitch - psi[0]
        for t in np.linspace(0, 1, root_gap_samples + 2)[1:-1]:
            a = a0 + t * (a1 - a0)
            pts.append((rf * np.cos(a), rf * np.sin(a)))
    return np.asarray(pts)


# Profile vertices closer than this to the chord of their neighbours are dropped: PhysX would drop
# them while cooking a hull anyway (its plane tolerance scales with the hull's size), and render
# and collision geometry must stay identical.
PROFILE_TOLERANCE_MM = 0.02


def slabs(p: GearParams) -> list[Slab]:
    validate(p)
    outer = simplify_ring(tooth_profile_mm(p), PROFILE_TOLERANCE_MM) * MM
    bore = regular_polygon(p.bore_diameter_mm / 2 * MM, p.bore_segments, circumscribed=True)
    holes = [bore]
    if p.lightening_holes:
        rc = lightening_hole_centre_radius_mm(p) * MM
        for i in range(p.lightening_holes):
            a = 2 * np.pi * i / p.lightening_holes + np.pi / p.lightening_holes
            hole = regular_polygon(p.lightening_hole_diameter_mm / 2 * MM, 24, circumscribed=True)
            holes.append(hole + rc * np.array([np.cos(a), np.sin(a)]))
    out = [Slab(0.0, p.face_width_mm * MM, outer, tuple(holes))]
    if p.hub_length_mm > 0:
        hub = regular_polygon(p.hub_diameter_mm / 2 * MM, p.bore_segments)
        out.append(Slab(p.face_width_mm * MM, (p.face_width_mm + p.hub_length_mm) * MM, hub, (bore,)))
    return out


def bore_radius_m(p: GearParams) -> float:
    return p.bore_diameter_mm / 2 * MM


def height_m(p: GearParams) -> float:
    return (p.face_width_mm + p.hub_length_mm) * MM


MODULES_MM = (0.8, 1.0, 1.25, 1.5, 2.0)


def sample(rng) -> GearParams:
    """A random valid gear for the seeded generator (rejection sampling over sane ranges)."""
    for _ in range(1000):
        m = float(rng.choice(MODULES_MM))
        max_teeth = int((GRIPPER_STROKE_MM - GRIP_MARGIN_MM) / m) - 2
        p = GearParams(module_mm=m, teeth=int(rng.integers(12, max_teeth + 1)),
                       face_width_mm=round(float(rng.uniform(5.0, 18.0)), 1))
        rf = root_radius_mm(p)
        p.bore_diameter_mm = round(float(rng.uniform(6.0, min(14.0, 2 * (rf - 2 * MIN_WALL_MM)))) * 2) / 2
        if rng.random() < 0.5:
            lo, hi = p.bore_diameter_mm + 2 * MIN_WALL_MM + 2.0, 2 * rim_inner_radius_mm(p)
            if hi > lo:
                p.hub_diameter_mm = round(float(rng.uniform(lo, min(hi, lo + 10.0))), 1)
                p.hub_length_mm = round(float(rng.uniform(3.0, 10.0)), 1)
        if rng.random() < 0.4:
            p.lightening_holes = int(rng.integers(3, 9))
            inner = max(p.bore_diameter_mm / 2, p.hub_diameter_mm / 2) + MIN_WALL_MM
            web = rim_inner_radius_mm(p) - inner
            p.lightening_hole_diameter_mm = round(float(rng.uniform(0.5, 0.9)) * (web - 2 * MIN_WALL_MM), 1)
        try:
            validate(p)
        except Exception:
            continue
        return p
    raise RuntimeError("gear sampler found no valid gear in 1000 draws")
