import numpy as np
import pytest

from yodo.errors import ConfigError
from yodo.sim.demonstrator.motion import HandPath, HumanMotionConfig, minimum_jerk, validate
from yodo.sim.demonstrator.record import motion_stats


def test_minimum_jerk_starts_and_stops_at_rest():
    tau = np.linspace(0, 1, 2001)
    s = minimum_jerk(tau)
    v = np.gradient(s, tau)
    a = np.gradient(v, tau)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3 and abs(a[1]) < 0.1 and abs(a[-2]) < 0.1
    assert v.max() == pytest.approx(1.875, rel=1e-3)  # the profile's peak speed


def _path(seed=0, tremor=True):
    start = np.eye(4)
    path = HandPath(start, np.random.default_rng(seed), tremor=tremor)
    far = np.eye(4)
    far[:3, 3] = (0.3, 0.1, 0.05)
    path.to(far, speed="free", label="transport")
    path.hesitate(label="last_inch")
    near = far.copy()
    near[2, 3] -= 0.02
    path.to(near, speed="contact", label="last_inch")
    return path


def test_a_path_is_seeded_and_ends_where_it_was_sent():
    a, b, c = _path(0), _path(0), _path(1)
    t = np.linspace(0, a.duration, 50)
    assert np.array_equal(np.stack([a.pose(x) for x in t]), np.stack([b.pose(x) for x in t]))
    assert a.duration != c.duration  # speeds and the hesitation are drawn
    end = a.pose(a.duration, tremor=False)
    assert np.allclose(end[:3, 3], (0.3, 0.1, 0.03))


def test_speeds_are_human_and_tremor_is_in_its_band():
    cfg = HumanMotionConfig()
    path = _path(3)
    t = np.arange(0, path.duration, 0.02)
    poses = np.stack([path.pose(x) for x in t])
    m = motion_stats(t, poses, path.segments)
    assert 0.3 < m["tremor_mm_p95"] < 1.2 and m["tremor_deg_rms"] < 0.6
    smooth = np.stack([path.pose(x, tremor=False)[:3, 3] for x in t])
    speed = np.linalg.norm(np.diff(smooth, axis=0), axis=1) / 0.02
    free = path.segments[0]
    mean_free = np.linalg.norm(free.end[:3, 3] - free.start[:3, 3]) / (free.t1 - free.t0)
    assert cfg.free_speed_m_s[0] <= mean_free <= cfg.free_speed_m_s[1]
    contact = path.segments[-1]
    in_contact = (t[1:] > contact.t0) & (t[1:] < contact.t1)
    assert speed[in_contact].max() < 1.9 * cfg.contact_speed_m_s[1]
    pause = path.segments[1]
    assert pause.speed == "pause" and cfg.hesitation_s[0] <= pause.t1 - pause.t0 <= cfg.hesitation_s[1]


def test_an_impossible_range_is_a_config_error():
    with pytest.raises(ConfigError, match="free_speed_m_s"):
        validate(HumanMotionConfig(free_speed_m_s=(0.2, 0.1)))
