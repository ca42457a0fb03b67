"""The model-free tracker on short rendered sequences, lost tracks, bad input, the thread."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.bench.tracker import load_specs, make_sequence, pose_errors, track_sequence
from yodo.errors import ConfigError
from yodo.observation import Frame, Intrinsics
from yodo.perception.cloud import PerceptionError
from yodo.perception.tracker import (ThreadedTracker, Tracker, TrackerConfig, TrackerError, View,
                                     in_free_space, validate)


@pytest.fixture(scope="module")
def specs(assets_dir):
    return {s.name: s for s in load_specs(assets_dir)}


@pytest.fixture(scope="module")
def carry(specs):
    spec = specs["gear2"]
    frames, gt, bg, oid = make_sequence(spec, "carry", 60, seed=11)
    return spec, frames, gt, bg, oid


def _all_finite(res):
    return np.isfinite(res.pose).all() and np.isfinite(res.confidence)


def test_short_sequence_stays_within_bounds(carry):
    spec, frames, gt, bg, oid = carry
    err, _, lost, results = track_sequence(frames, gt, bg, oid, spec.bounds)
    assert not lost.any()
    assert err[:, 0].mean() < 2.0 and err[:, 0].max() < 5.0  # mm
    assert err[:, 1].mean() < 2.0 and err[:, 1].max() < 5.0  # deg, modulo the z symmetry
    assert min(r.confidence for r in results) > 0.3
    assert all(_all_finite(r) for r in results)


def test_cell_insertion_sequence(specs):
    spec = specs["battery4"]
    frames, gt, bg, oid = make_sequence(spec, "insert", 40, seed=12)
    err, _, lost, _ = track_sequence(frames, gt, bg, oid, spec.bounds)
    assert not lost.any()
    assert err[:, 0].mean() < 2.0 and err[:, 1].mean() < 2.0


def _started(carry, **kw):
    spec, frames, gt, bg, oid = carry
    tr = Tracker(TrackerConfig(**kw), background_depth=bg)
    tr.start(frames[0], frames[0].segmentation == oid, gt[0], bounds=spec.bounds)
    return tr


def _shifted(frame, dx):
    """The same frame with the object's world moved: the camera moved by -dx instead."""
    T = frame.world_T_camera.copy()
    T[:3, 3] -= dx
    return Frame(frame.gray, frame.depth, frame.segmentation, frame.intrinsics, T,
                 frame.timestamp_s)


def test_lost_when_the_object_leaves_the_view(carry):
    spec, frames, gt, bg, oid = carry
    tr = _started(carry)
    res = tr.step(_shifted(frames[1], np.array([0.0, 0.0, 5.0])))  # object far behind camera
    assert res.lost and res.confidence == 0.0 and "view" in res.reason
    assert _all_finite(res)
    res = tr.step(frames[2])  # lost is sticky until start() again
    assert res.lost
    tr.start(frames[2], frames[2].segmentation == oid, gt[2], bounds=spec.bounds)
    assert not tr.step(frames[3]).lost


def test_a_hidden_object_keeps_its_pose_and_a_gone_one_is_lost(carry):
    spec, frames, gt, bg, oid = carry
    patience = TrackerConfig().lost_patience
    f = frames[1]
    # The caller's mask leaves nothing, then depth goes missing: nothing says the object moved.
    tr = _started(carry)
    for k in range(patience + 2):
        res = tr.step(f, mask=np.zeros(f.depth.shape, bool))
        assert not res.lost and _all_finite(res)
    tr = _started(carry)
    for depth in (np.zeros_like(f.depth), np.full_like(f.depth, np.nan)):
        res = tr.step(Frame(f.gray, depth, f.segmentation, f.intrinsics, f.world_T_camera))
        assert not res.lost and _all_finite(res) and res.reason
    # Its place seen empty (the background's depth there) for lost_patience frames: lost.
    tr = _started(carry)
    gone = Frame(f.gray, bg.copy(), f.segmentation, f.intrinsics, f.world_T_camera)
    results = [tr.step(gone) for _ in range(patience)]
    assert not any(r.lost for r in results[:-1])
    assert results[-1].lost and "seen empty" in results[-1].reason and _all_finite(results[-1])


def test_bad_start_is_a_clear_error(carry):
    spec, frames, gt, bg, oid = carry
    tr = Tracker(background_depth=bg)
    with pytest.raises(TrackerError):
        tr.step(frames[0])
    with pytest.raises(PerceptionError):
        tr.start(frames[0], np.zeros(frames[0].depth.shape, bool), gt[0])
    f = frames[0]
    with pytest.raises(PerceptionError):
        tr.start(Frame(f.gray, np.zeros_like(f.depth), f.segmentation, f.intrinsics,
                       f.world_T_camera), f.segmentation == oid, gt[0])
    with pytest.raises(PerceptionError):
        tr.start(f, f.segmentation == oid, np.full((4, 4), np.nan))
    with pytest.raises(ConfigError, match="lost_confidence"):
        validate(TrackerConfig(lost_confidence=1.5))


def test_keyframes_join_by_view_angle_up_to_the_cap(carry):
    spec, frames, gt, bg, oid = carry
    tr = _started(carry, keyframe_capacity=3)
    for f in frames[1:]:
        tr.step(f)
    pool = tr.keyframes
    assert 2 <= len(pool) <= 3
    assert pool.keyframes[0].frame_index == 0  # the anchor is never evicted
    R = [k.camera_R_object for k in pool.keyframes]
    from yodo.perception.keyframes import view_angle_deg
    assert all(view_angle_deg(R[i], R[j]) >= 10.0 - 1e-6
               for i in range(len(R)) for j in range(i))


def test_fingers_that_close_in_are_kept_out_of_the_track(carry):
    # The fingers come down onto the gear's rim after the first frame, into space the first
    # keyframe saw empty; the rim's gate lets their sides in.
    spec, frames, gt, bg, oid = carry
    foreign = {}
    for carve in (0, TrackerConfig().carve_keyframes):
        tr = _started(carry, carve_keyframes=carve)
        masks = [tr.step(f).mask for f in frames[1:30]]
        foreign[carve] = sum(int(np.count_nonzero(f.segmentation.reshape(-1)[m] != oid))
                             for f, m in zip(frames[1:30], masks))
    assert foreign[0] > 500
    assert foreign[TrackerConfig().carve_keyframes] < 0.25 * foreign[0]


def test_free_space_forgives_a_pixel_at_the_silhouette():
    K = Intrinsics(50.0, 50.0, 20.0, 15.0, 40, 30)
    depth = np.full((30, 40), 1.0, np.float32)
    depth[10:20, 10:20] = 0.8  # a box in front of a wall
    depth[0, 0] = 0.0  # a missing reading
    pt = lambda u, v, z: np.array([[(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z]])  # noqa
    assert in_free_space(depth, K, pt(30, 15, 0.8), 0.001)[0]  # in front of the wall
    assert not in_free_space(depth, K, pt(15, 15, 0.8), 0.001)[0]  # on the box
    assert in_free_space(depth, K, pt(20, 15, 0.8), 0.001)[0]  # a pixel off its edge
    assert not in_free_space(depth, K, pt(0, 0, 0.5), 0.001)[0]  # no evidence of anything
    view = View.of(depth, K, np.eye(4), spread_px=1)
    assert not in_free_space(view.depth, K, pt(20, 15, 0.8), 0.001)[0]
    assert in_free_space(view.depth, K, pt(22, 15, 0.8), 0.001)[0]
    assert in_free_space(view.depth, K, pt(0, 0, 0.5), 0.001)[0]  # its neighbours' reading
    assert not in_free_space(view.depth, K, pt(-5, 0, 0.5), 0.001)[0]  # outside the image


def test_threaded_tracker_matches_synchronous(carry):
    spec, frames, gt, bg, oid = carry
    sync = _started(carry)
    expected = [sync.step(f).pose for f in frames[1:12]]
    with ThreadedTracker(Tracker(background_depth=bg)) as threaded:
        threaded.start(frames[0], frames[0].segmentation == oid, gt[0], bounds=spec.bounds)
        for f, T in zip(frames[1:12], expected):
            threaded.submit(f)
            res = threaded.wait()
            assert np.allclose(res.pose, T, atol=1e-9)
        assert threaded.latest().timestamp_s == frames[11].timestamp_s
        assert threaded.processed == 11
    err = pose_errors(threaded.latest().pose, gt[11])
    assert err[0] < 3.0


def test_bench_takes_tracker_settings():
    from yodo.bench.tracker import _parse

    opts, cfg = _parse(["sequences=2", "slide_range_m=0.02", "redetect_angles_deg=(-5,0,5)"])
    assert opts.sequences == 2 and cfg.slide_range_m == 0.02
    assert cfg.redetect_angles_deg == (-5.0, 0.0, 5.0)
    with pytest.raises(ConfigError, match="lost_confidence"):
        _parse(["lost_confidence=2"])
