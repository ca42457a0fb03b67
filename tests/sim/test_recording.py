"""Cell recordings: the camera's rate, the phases, the ground truth beside the frames, the disk."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.errors import ArtifactError
from yodo.sim.recording import PHASES, CellRecording


def test_an_episode_is_recorded_at_the_camera_rate_through_every_phase(gear_recording):
    rec = gear_recording
    assert rec.meta["oracle_success"] and rec.meta["task"] == "gear_insertion"
    assert np.allclose(np.diff(rec.t), 0.1, atol=0.021)  # 10 Hz on a 50 Hz control clock
    # The phases come in order, each for some frames.
    order = [p for k, p in enumerate(rec.phase) if k == 0 or p != rec.phase[k - 1]]
    assert order == list(PHASES)
    assert rec.mask0.sum() == rec.visible_px[0] > 200
    # Grasped from the grasp on: the fingers commanded shut and stopped on the gear.
    grasp = np.flatnonzero(rec.phase == "grasp")[0]
    assert rec.opening_cmd_m[grasp - 1] > 0.02 and rec.opening_cmd_m[grasp + 5] == 0.0
    assert rec.opening_m[grasp + 5] > 0.03  # a 39 mm gear between the pads
    # The object moved with the hand and ended elsewhere; the background shows no object.
    assert np.linalg.norm(rec.object_pose[-1][:3, 3] - rec.object_pose[0][:3, 3]) > 0.1
    d0, bg = rec.depth[0][rec.mask0], rec.background[rec.mask0]
    assert np.median(bg - d0) > 0.005  # the table behind the gear is further than the gear


def test_recordings_round_trip_and_a_damaged_one_is_refused(gear_recording, tmp_path):
    rec = gear_recording
    path = rec.save(tmp_path / "episode.npz")
    back = CellRecording.load(path)
    assert back.meta == rec.meta and back.intrinsics == rec.intrinsics
    for name in ("gray", "depth", "background", "t", "arm_q", "opening_m", "opening_cmd_m",
                 "object_pose", "phase", "mask0", "visible_px", "bounds"):
        assert np.array_equal(getattr(back, name), getattr(rec, name)), name
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically
    obs = back.observation(10)
    assert obs.frame.depth.shape == (rec.intrinsics.height, rec.intrinsics.width)
    assert not obs.frame.segmentation.any()  # a real sensor gives no labels
    bad = tmp_path / "bad.npz"
    bad.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ArtifactError, match="corrupt cell recording"):
        CellRecording.load(bad)
    with pytest.raises(ArtifactError, match="missing"):
        CellRecording.load(tmp_path / "none.npz")
