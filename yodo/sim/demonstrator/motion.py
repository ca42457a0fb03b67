"""How a person moves a hand: minimum-jerk segments between waypoints, speeds drawn from a human
range (fast in free space, slow in contact), a hesitation before contact, and physiological
tremor (8-12 Hz, about 0.5-1 mm and 0.5 degrees) on top of it all. Seeded: the same rng gives
the same path.

``HandPath.pose(t)`` is the hand's world pose at simulated time t; ``events`` are the moments
the hand closes on the object and lets go.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from yodo.errors import require


@dataclass
class HumanMotionConfig:
    # Mean speed of a segment, drawn per segment (the peak of a minimum-jerk segment is 1.875x).
    free_speed_m_s: tuple[float, float] = (0.05, 0.09)
    near_speed_m_s: tuple[float, float] = (0.015, 0.03)  # the last centimetres to a grasp or a contact
    contact_speed_m_s: tuple[float, float] = (0.004, 0.008)
    turn_speed_deg_s: tuple[float, float] = (45.0, 90.0)
    min_segment_s: float = 0.3
    hesitation_s: tuple[float, float] = (0.4, 0.9)
    tremor_mm: tuple[float, float] = (0.5, 1.0)  # peak displacement, drawn per demonstration
    tremor_deg: float = 0.5
    tremor_hz: tuple[float, float] = (8.0, 12.0)


SPEEDS = ("free", "near", "contact")


def validate(cfg: HumanMotionConfig, prefix: str = "motion") -> None:
    for name in ("free_speed_m_s", "near_speed_m_s", "contact_speed_m_s", "turn_speed_deg_s",
                 "hesitation_s", "tremor_mm", "tremor_hz"):
        lo, hi = getattr(cfg, name)
        require(0 <= lo <= hi and np.isfinite(hi), f"{prefix}.{name}",
                f"must be a range [lo, hi] with 0 <= lo <= hi, got {[lo, hi]}")
    for name in ("free_speed_m_s", "near_speed_m_s", "contact_speed_m_s", "turn_speed_deg_s"):
        require(getattr(cfg, name)[0] > 0, f"{prefix}.{name}", "speeds must be > 0")
    require(cfg.min_segment_s > 0, f"{prefix}.min_segment_s", "must be > 0")
    require(cfg.tremor_deg >= 0, f"{prefix}.tremor_deg", "must be >= 0")


def minimum_jerk(tau):
    """The minimum-jerk profile s(tau) on [0, 1]: zero velocity and acceleration at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


@dataclass
class Segment:
    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    label: str  # the demo's phase while it runs
    speed: str  # one of SPEEDS, or "pause"


class Tremor:
    """Band-limited hand tremor: per axis, two sinusoids at frequencies drawn in the band."""

    def __init__(self, rng: np.random.Generator, cfg: HumanMotionConfig):
        amp = rng.uniform(*cfg.tremor_mm) * 1e-3
        self.freq = rng.uniform(*cfg.tremor_hz, size=(2, 6))
        self.phase = rng.uniform(0, 2 * np.pi, size=(2, 6))
        weights = np.array([[0.65], [0.35]])
        # The vector's peak is about the drawn amplitude: each axis carries 1/sqrt(3) of it.
        self.amp = weights * np.r_[[amp / np.sqrt(3)] * 3, [np.radians(cfg.tremor_deg) / np.sqrt(3)] * 3]
        self.peak_mm = amp * 1e3

    def offset(self, t: float) -> np.ndarray:
        """(6,) translation (m) and rotation vector (rad) at time t."""
        return (self.amp * np.sin(2 * np.pi * self.freq * t + self.phase)).sum(0)


class HandPath:
    """A hand's path, built segment by segment from its start pose."""

    def __init__(self, start: np.ndarray, rng: np.random.Generator,
                 cfg: HumanMotionConfig | None = None, *, tremor: bool = True):
        self.cfg = cfg or HumanMotionConfig()
        validate(self.cfg)
        self.rng = rng
        self.segments: list[Segment] = []
        self.events: list[tuple[float, str]] = []  # (t, "grasp" | "release")
        self._end = np.asarray(start, np.float64)
        self._t = 0.0
        self.tremor = Tremor(rng, self.cfg) if tremor else None

    @property
    def duration(self) -> float:
        return self._t

    @property
    def end(self) -> np.ndarray:
        return self._end.copy()

    def to(self, target: np.ndarray, *, speed: str, label: str) -> None:
        """A minimum-jerk segment to target at a speed drawn from the named range."""
        cfg = self.cfg
        target = np.asarray(target, np.float64)
        dist = float(np.linalg.norm(target[:3, 3] - self._end[:3, 3]))
        turn = float(np.degrees(Rotation.from_matrix(self._end[:3, :3].T @ target[:3, :3]).magnitude()))
        v = self.rng.uniform(*getattr(cfg, f"{speed}_speed_m_s"))
        w = self.rng.uniform(*cfg.turn_speed_deg_s)
        duration = max(dist / v, turn / w, cfg.min_segment_s)
        self._add(duration, target, label, speed)

    def pause(self, seconds: float, *, label: str) -> None:
        self._add(seconds, self._end, label, "pause")

    def hesitate(self, *, label: str) -> None:
        """A person slows to a stop and waits a moment before making contact."""
        self.pause(self.rng.uniform(*self.cfg.hesitation_s), label=label)

    def event(self, name: str) -> None:
        self.events.append((self._t, name))

    def _add(self, duration: float, target: np.ndarray, label: str, speed: str) -> None:
        self.segments.append(Segment(self._t, self._t + duration, self._end, target, label, speed))
        self._t += duration
        self._end = target

    def segment_at(self, t: float) -> Segment:
        for seg in self.segments:
            if t < seg.t1:
                return seg
        return self.segments[-1]

    def pose(self, t: float, *, tremor: bool = True) -> np.ndarray:
        seg = self.segment_at(t)
        s = float(minimum_jerk((t - seg.t0) / max(seg.t1 - seg.t0, 1e-9)))
        T = np.eye(4)
        T[:3, 3] = (1 - s) * seg.start[:3, 3] + s * seg.end[:3, 3]
        ends = Rotation.from_matrix(np.stack([seg.start[:3, :3], seg.end[:3, :3]]))
        T[:3, :3] = Slerp([0.0, 1.0], ends)(s).as_matrix()
        if tremor and self.tremor is not None:
            d = self.tremor.offset(t)
            T[:3, 3] += d[:3]
            T[:3, :3] = Rotation.from_rotvec(d[3:]).as_matrix() @ T[:3, :3]
        return T
