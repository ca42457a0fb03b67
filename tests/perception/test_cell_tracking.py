"""The tracker in the cell, on recorded oracle episodes: the object at rest under the arm, the
grasp and lift, fast transport with the hand as the prior, and a cell let go upright on its
platform."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.bench.tracker_cell import track_recording
from yodo.errors import ConfigError
from yodo.perception.cell_tracking import CellTrackingConfig, holds_object, validate


def _phase(rec, name):
    return np.flatnonzero(rec.phase == name)


def _held(rec):
    return np.array([holds_object(rec.opening_cmd_m[i], rec.opening_m[i])
                     for i in range(len(rec))])


def test_at_rest_under_the_approaching_arm_the_object_is_not_lost(gear_recording):
    rec = gear_recording
    frames = _phase(rec, "approach")[1:]
    # The arm comes down over the gear: its TCP ends within 7 cm of the gear, above it.
    from yodo.perception.robot_mask import RobotMasker

    masker = RobotMasker()
    tcp = np.array([masker.model.link_pose(masker.full_q(rec.arm_q[i], rec.opening_m[i]),
                                           "tcp")[:3, 3] for i in frames])
    gap = np.linalg.norm(tcp - rec.object_pose[0][:3, 3], axis=1)
    assert gap[0] > 0.2 and gap.min() < 0.07
    err, _, lost, results = track_recording(rec, frames=frames)
    assert not lost.any()
    assert err[:, 0].max() < 0.5 and err[:, 1].max() < 1.0


def test_grasp_and_lift_stay_within_2mm(gear_recording):
    rec = gear_recording
    frames = np.arange(1, _phase(rec, "grasp")[-1] + 1)
    lifted = rec.object_pose[frames[-1]][2, 3] - rec.object_pose[0][2, 3]
    assert lifted > 0.05
    err, _, lost, _ = track_recording(rec, frames=frames)
    assert not lost.any()
    assert err[:, 0].max() < 2.0 and err[:, 1].max() < 2.0


def test_carried_at_40mm_a_frame_the_hand_prior_keeps_the_track(gear_recording):
    rec = gear_recording
    # Every third frame of the transport: 40 mm and more between the frames the tracker sees.
    transport = _phase(rec, "transport")
    frames = np.concatenate([np.arange(1, transport[0]), transport[::3]])
    step = np.linalg.norm(np.diff(rec.object_pose[frames][:, :3, 3], axis=0), axis=1)
    assert step.max() > 0.04
    err, _, lost, _ = track_recording(rec, frames=frames)
    assert not lost.any()
    assert err[:, 0].max() < 3.0
    carried = np.flatnonzero(step > 0.03) + 1  # the frames it arrived at from far
    assert err[carried, 0].max() < 2.0
    # The prior is what keeps it: the same frames without it lose the gear or place it far off.
    err0, _, lost0, _ = track_recording(rec, frames=frames, hand_prior=False)
    assert lost0.any() or err0[carried, 0].max() > 10.0


def test_a_cell_let_go_upright_stays_where_the_hand_left_it(record_in_cell):
    # battery8 let go on its platform, its top end uncovered as the hand draws back: two fits
    # under 1 cm each once sank it 15 mm down its axis into the platform, and it stayed there.
    rec = record_in_cell("battery_standing", 872334325, instance="battery8")
    assert rec.meta["oracle_success"]
    err, _, lost, _ = track_recording(rec)
    held = _held(rec)[1:]
    after = np.arange(len(held)) > np.flatnonzero(held)[-1]
    assert not lost.any() and after.sum() > 20
    assert err[after, 0].max() < 2.0 and err[after, 1].max() < 2.0


def test_holding_is_read_off_the_command_and_the_opening():
    assert holds_object(0.0, 0.039)  # shut on a 39 mm gear
    assert not holds_object(0.0, 0.0)  # shut on nothing
    assert not holds_object(0.025, 0.039)  # still open
    with pytest.raises(ConfigError, match="robot_margin_m"):
        validate(CellTrackingConfig(robot_margin_m=-1.0))
