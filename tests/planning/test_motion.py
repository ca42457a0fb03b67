"""Arm motions at the control rate: the straight-line TCP motion of insertion phases."""

from __future__ import annotations

import numpy as np
import pytest

from yodo.planning.motion import ArmMotion, MotionFailure
from yodo.robot.kinematics import ArmModel

READY = np.array([0.0, 0.7, 0.0, -1.6, 0.0, 0.85, 0.0])
PERIOD_S = 0.02


@pytest.fixture(scope="module")
def arm():
    return ArmModel()


def _motion(arm, sent):
    return ArmMotion(arm, lambda q, opening: sent.append(np.array(q)), PERIOD_S,
                     q=READY.copy(), opening=0.0)


def _off_line(p, a, b) -> float:
    u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + u * (b - a))))


@pytest.mark.parametrize("move, turn, speed", [
    ((0.0, 0.0, -0.03), 0.0, 0.01),  # an insertion: straight down, slowly
    ((0.12, -0.05, 0.04), 0.0, 0.06),  # a fast move near objects
    ((0.02, 0.0, 0.0), 0.4, 0.06),  # a move that turns the hand about its axis
])
def test_move_line_keeps_the_tcp_on_the_line(arm, move, turn, speed):
    sent = []
    motion = _motion(arm, sent)
    start = arm.fk(READY)
    goal = start.copy()
    goal[:3, 3] += move
    c, s = np.cos(turn), np.sin(turn)
    goal[:3, :3] = start[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    solved = []
    ik = motion.ik
    motion.ik = lambda *a, **k: solved.append(1) or ik(*a, **k)
    motion.move_line(goal, speed)
    dist = np.linalg.norm(move)
    assert len(sent) == int(np.ceil(max(dist / speed, turn / 0.5) / PERIOD_S))
    # Far fewer IK solves than control steps, and none of them missed.
    assert 1 <= len(solved) <= max(len(sent) // 10 + 1, int(np.ceil(dist / 0.005)) + 1,
                                   int(np.ceil(turn / 0.05)) + 1)
    path = np.array([arm.fk(q)[:3, 3] for q in sent])
    worst = max(_off_line(p, start[:3, 3], goal[:3, 3]) for p in path)
    assert worst < 2e-5, f"the TCP left the line by {worst * 1e3:.3f} mm"
    # Progress along the line is monotonic, and the motion ends on the target.
    along = (path - start[:3, 3]) @ (goal[:3, 3] - start[:3, 3])
    assert np.all(np.diff(along) > 0) or dist == 0
    end = arm.fk(sent[-1])
    assert np.linalg.norm(end[:3, 3] - goal[:3, 3]) < 1e-4
    assert np.allclose(end[:3, :3], goal[:3, :3], atol=2e-3)
    assert np.array_equal(motion.q, sent[-1])


def test_move_line_out_of_reach_is_a_motion_failure(arm):
    sent = []
    motion = _motion(arm, sent)
    goal = arm.fk(READY)
    goal[:3, 3] += (2.0, 0.0, 0.0)  # two metres further out than the arm reaches
    with pytest.raises(MotionFailure, match="left the workspace") as failure:
        motion.move_line(goal, 0.5)
    assert failure.value.reason == "planning_failed"


def test_line_reachable_foretells_move_line_and_sends_nothing(arm):
    sent = []
    motion = _motion(arm, sent)
    near, far = arm.fk(READY), arm.fk(READY)
    near[:3, 3] += (0.05, 0.0, 0.08)
    far[:3, 3] += (2.0, 0.0, 0.0)
    assert motion.line_reachable(READY, near, 0.06)
    assert not motion.line_reachable(READY, far, 0.06)
    assert sent == [] and np.array_equal(motion.q, READY)
    motion.move_line(near, 0.06)  # what it foretold
    assert np.linalg.norm(arm.fk(sent[-1])[:3, 3] - near[:3, 3]) < 1e-4
