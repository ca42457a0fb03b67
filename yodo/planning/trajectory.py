"""Time parameterisation of a joint-space path into a trajectory sampled at the control period.

The path is a polyline in joint space whose straight segments were collision-checked, so the
trajectory must not cut corners. Each segment therefore runs as one synchronised trapezoidal
velocity profile: all joints follow q(t) = q_a + s(t) (q_b - q_a) with the same s(t) in [0, 1],
starting and ending at rest, as fast as the slowest joint's velocity and acceleration limits
allow. The segment's duration is then rounded up to whole control periods (stretching a
profile in time only lowers its velocities and accelerations), so every waypoint is a sample
and the samples are uniformly spaced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from yodo.errors import YodoError


@dataclass(frozen=True)
class JointTrajectory:
    """Samples t[k] = k * control_period_s of position, velocity and acceleration."""

    t: np.ndarray = field(repr=False)  # (N,) seconds, from 0 to duration_s
    q: np.ndarray = field(repr=False)  # (N, n) rad
    qd: np.ndarray = field(repr=False)  # (N, n) rad/s
    qdd: np.ndarray = field(repr=False)  # (N, n) rad/s^2, piecewise constant (the profile's phases)
    control_period_s: float

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])


def _limits(values, n: int, what: str) -> np.ndarray:
    v = np.broadcast_to(np.asarray(values, np.float64), (n,)).copy()
    if not np.isfinite(v).all() or (v <= 0).any():
        raise YodoError(f"{what}: expected {n} positive finite limits, got {values!r}")
    return v


def time_parameterize(waypoints, *, control_period_s: float, velocity_limits,
                      acceleration_limits) -> JointTrajectory:
    """Trajectory through the waypoints (K, n), stopping at each, within the per-joint limits."""
    path = np.asarray(waypoints, np.float64)
    if path.ndim != 2 or len(path) < 1 or not np.isfinite(path).all():
        raise YodoError(f"waypoints: expected a finite (K, n) array, got shape {path.shape}")
    if not (math.isfinite(control_period_s) and control_period_s > 0):
        raise YodoError(f"control_period_s must be > 0, got {control_period_s}")
    n = path.shape[1]
    vmax = _limits(velocity_limits, n, "velocity_limits")
    amax = _limits(acceleration_limits, n, "acceleration_limits")
    dt = float(control_period_s)

    deltas = np.diff(path, axis=0)
    deltas = deltas[np.abs(deltas).max(axis=1) > 1e-12] if len(deltas) else deltas
    starts = np.cumsum(np.vstack([path[:1], deltas]), axis=0)[:-1]
    # Per segment, the limits of s: the joint that moves farthest relative to its limit binds.
    with np.errstate(divide="ignore"):
        s_vel = np.min(vmax / np.abs(deltas), axis=1)
        s_acc = np.min(amax / np.abs(deltas), axis=1)
    peak = np.minimum(s_vel, np.sqrt(s_acc))  # a triangle profile when the cruise never comes
    ramp = peak / s_acc
    duration = ramp + 1.0 / peak
    steps = np.ceil(duration / dt - 1e-9).astype(np.int64)
    stretch = steps * dt / duration  # >= 1: time scaling that lands each segment on the grid

    t = np.arange(int(steps.sum()) + 1) * dt
    seg_end = np.cumsum(steps)
    q = np.empty((len(t), n))
    qd = np.zeros((len(t), n))
    qdd = np.zeros((len(t), n))
    q[0] = path[0]
    k = np.arange(1, len(t))
    seg = np.searchsorted(seg_end, k, side="left")  # sample k ends inside segment seg
    local = (k - np.concatenate([[0], seg_end])[seg]) * dt / stretch[seg]  # profile time
    T, tr, a, v = duration[seg], ramp[seg], s_acc[seg], peak[seg]
    accelerating, decelerating = local < tr, local > T - tr
    s = np.where(accelerating, 0.5 * a * local**2,
                 np.where(decelerating, 1.0 - 0.5 * a * (T - local) ** 2,
                          0.5 * a * tr**2 + v * (local - tr)))
    sd = np.where(accelerating, a * local, np.where(decelerating, a * (T - local), v))
    sdd = np.where(accelerating, a, np.where(decelerating, -a, 0.0))
    s = np.where(k == seg_end[seg], 1.0, s)  # exact waypoints, free of rounding
    sd = np.where(k == seg_end[seg], 0.0, sd)
    q[1:] = starts[seg] + s[:, None] * deltas[seg]
    qd[1:] = (sd / stretch[seg])[:, None] * deltas[seg]
    qdd[1:] = (sdd / stretch[seg] ** 2)[:, None] * deltas[seg]
    return JointTrajectory(t, q, qd, qdd, dt)
