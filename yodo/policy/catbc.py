"""Category-level behaviour cloning (paper Alg. 1), its pieces as they come in.

A sub-goal is a pose of the object's category frame; an object symmetric about its axis (every
instance here) reaches it in any of its symmetric equivalents (rotations about the frame's z in
``step_deg`` steps, and the half turn about x where the instance is flip-symmetric). Among them,
CatBC takes the first, nearest the current pose first, whose hand pose has a collision-free IK
solution (the appendix's symmetry handling): nearest, so that the hand turns least; feasible, as
the nearest one may put the wrist past a joint limit or into the cell.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from yodo.errors import YodoError
from yodo.perception.cloud import rotation_angle_deg


# Whether a task's goal holds for the object turned end over end as well (the appendix's
# symmetry handling, at the category level): a gear goes down its shaft either face first; a
# cell's polarity decides which end goes where.
GOAL_FLIP = {"gear_insertion": True, "battery_standing": False, "battery_assembly": False}


def symmetric_goals(goal: np.ndarray, *, step_deg: float = 5.0, flip: bool = False) -> np.ndarray:
    """(M, 4, 4) the equivalents of a category-frame goal pose under the object's symmetry."""
    if not 0 < step_deg <= 360:
        raise YodoError(f"symmetry step must be in (0, 360] degrees, got {step_deg}")
    spins = Rotation.from_euler("z", np.arange(0.0, 360.0, step_deg)[:, None], degrees=True)
    turns = [np.eye(3)] + ([np.diag([1.0, -1.0, -1.0])] if flip else [])
    out = []
    for T in turns:
        for R in spins.as_matrix():
            g = np.asarray(goal, np.float64).copy()
            g[:3, :3] = g[:3, :3] @ R @ T
            out.append(g)
    return np.stack(out)


def by_distance(goals: np.ndarray, current: np.ndarray, *, hand_T_box: np.ndarray | None = None,
                upright_step_deg: float = 5.0) -> np.ndarray:
    """Indices of goals, nearest current's orientation first (ties by index).

    With hand_T_box (the hold), goals whose hand stands most upright come first (its tilt
    from straight down, in ``upright_step_deg`` bins), then the nearest: of a lying cell's turns
    about its axis the nearest may roll the hand, and a rolled hand dips a fingertip into the
    tray's wall (a gear's or a standing cell's turns are about the vertical: they all tilt the
    hand alike)."""
    angle = np.round([rotation_angle_deg(current[:3, :3].T @ g[:3, :3]) for g in goals], 7)
    if hand_T_box is None:
        return np.argsort(angle, kind="stable")
    down = np.array([(g[:3, :3] @ np.linalg.inv(hand_T_box)[:3, :3])[:, 2] @ [0, 0, -1.0]
                     for g in goals])
    tilt = np.floor(np.degrees(np.arccos(np.clip(down, -1, 1))) / upright_step_deg)
    return np.lexsort((np.arange(len(goals)), angle, tilt))


def choose_goal(goals: np.ndarray, current: np.ndarray, feasible: Callable[[np.ndarray], object],
                *, hand_T_box: np.ndarray | None = None):
    """(index, feasible's answer) of the first goal in ``by_distance``'s order for which
    feasible(goal) answers (a collision-free IK solution of the hand there, say), or None."""
    for i in by_distance(goals, current, hand_T_box=hand_T_box):
        answer = feasible(goals[i])
        if answer is not None:
            return int(i), answer
    return None


def continuous(goals: np.ndarray, start: np.ndarray, *, step_deg: float = 5.0,
               flip: bool = False) -> np.ndarray:
    """(K, 4, 4) each goal's equivalent nearest the one before it, the first nearest start.

    A parsed demo's turn about the symmetry axis is unobservable and may jump between
    sub-goals (a cell's by 120 degrees as the tracker's model fit gives way to the end's); a
    hand that followed the jumps would roll about the cell's axis for nothing."""
    out, before = [], np.asarray(start, np.float64)
    for goal in goals:
        options = symmetric_goals(goal, step_deg=step_deg, flip=flip)
        before = options[by_distance(options, before)[0]]
        out.append(before)
    return np.stack(out) if out else np.zeros((0, 4, 4))
