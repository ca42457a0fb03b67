import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yodo.perception.cloud import rotation_angle_deg
from yodo.policy.catbc import by_distance, choose_goal, continuous, symmetric_goals


def _pose(rotvec, t=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def test_symmetric_goals_keep_the_axis_and_the_place():
    goal = _pose([0.2, -0.1, 0.7], (0.1, 0.2, 0.3))
    spins = symmetric_goals(goal, step_deg=5.0)
    assert len(spins) == 72 and np.allclose(spins[:, :3, 3], goal[:3, 3])
    assert np.allclose(spins[:, :3, 2], goal[:3, 2])  # every one keeps the z axis
    both = symmetric_goals(goal, step_deg=5.0, flip=True)
    assert len(both) == 144 and np.allclose(both[72:, :3, 2], -goal[:3, 2])
    assert np.allclose(spins[0], goal)


def test_the_nearest_feasible_equivalent_is_chosen():
    goal = np.eye(4)
    goals = symmetric_goals(goal, step_deg=5.0)
    current = _pose([0.0, 0.0, np.radians(31.0)])  # the hand is turned 31 deg about the axis
    order = by_distance(goals, current)
    assert list(order[:3]) == [6, 7, 5]  # 30 deg (1 away), 35 (4 away), 25 (6 away)
    # The nearest two have no collision-free IK solution: the third nearest is taken.
    blocked = {6, 7}
    tried = []

    def feasible(g):
        k = int(round(np.degrees(np.arctan2(g[1, 0], g[0, 0])) / 5.0)) % 72
        tried.append(k)
        return None if k in blocked else f"q{k}"

    i, answer = choose_goal(goals, current, feasible)
    assert (i, answer) == (5, "q5") and tried == [6, 7, 5]
    assert choose_goal(goals, current, lambda g: None) is None


def test_an_impossible_step_is_refused():
    from yodo.errors import YodoError

    with pytest.raises(YodoError, match="symmetry step"):
        symmetric_goals(np.eye(4), step_deg=0.0)


def test_an_upright_hand_comes_first_among_a_lying_objects_turns():
    # A cell lying along x, held from above; its turns about its own axis roll the hand.
    lying = _pose([0.0, np.pi / 2, 0.0])
    hold = np.linalg.inv(np.diag([1.0, -1.0, -1.0, 1.0])) @ lying  # tcp_T_box: hand straight down
    goals = symmetric_goals(lying, step_deg=10.0)
    current = goals[3]  # the object now as the goal turned by 30 degrees: the hand rolled 30
    order = by_distance(goals, current, hand_T_box=hold)
    assert order[0] == 0 and by_distance(goals, current)[0] == 3


def test_the_way_in_keeps_each_turn_about_the_axis_near_the_one_before():
    """A parse's turn about a cell's axis can jump between sub-goals (it is unobservable): the
    equivalents the way in is checked with follow on from each other, and from the start."""
    spin = Rotation.from_euler("z", [[0.0], [3.0], [123.0], [121.0]], degrees=True).as_matrix()
    goals = np.tile(np.eye(4), (4, 1, 1))
    goals[:, :3, :3] = Rotation.from_euler("y", 80.0, degrees=True).as_matrix() @ spin
    goals[:, 0, 3] = [0.0, 0.01, 0.02, 0.03]
    start = goals[0].copy()
    way = continuous(goals, start, step_deg=5.0)
    turns = [rotation_angle_deg(a[:3, :3].T @ b[:3, :3]) for a, b in zip(way[:-1], way[1:])]
    assert max(turns) < 5.0 and rotation_angle_deg(start[:3, :3].T @ way[0][:3, :3]) < 1e-4
    assert np.allclose(way[:, :3, 3], goals[:, :3, 3])
    assert np.allclose(way[:, :3, 2], goals[:, :3, 2])  # the axis as the parse has it
    # A flipped start (a gear face down) keeps the flip.
    flipped = start @ np.diag([1.0, -1.0, -1.0, 1.0])
    assert np.allclose(continuous(goals, flipped, flip=True)[:, :3, 2], -goals[:, :3, 2])
