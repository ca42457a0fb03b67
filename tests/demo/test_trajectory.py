import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from yodo.demo.trajectory import (ReceptacleDistance, discretise, keypose_index,
                                  rotation_distance_deg)


def _poses(n=400, seed=0):
    """A wobbly descent with turns, in small uneven steps."""
    rng = np.random.default_rng(seed)
    T = np.repeat(np.eye(4)[None], n, axis=0)
    z = 0.12 - np.cumsum(rng.uniform(0, 0.6e-3, n))
    T[:, :3, 3] = np.c_[1e-3 * np.sin(np.arange(n) / 9), np.zeros(n), z]
    angles = np.cumsum(rng.uniform(0, 0.4, n))
    T[:, :3, :3] = Rotation.from_euler("xz", np.c_[np.radians(angles) / 3, np.radians(angles)]).as_matrix()
    return T


@pytest.mark.parametrize("axis", [False, True])
def test_sub_goals_are_2mm_or_2deg_apart_and_keep_the_last(axis):
    T = _poses()
    kept = discretise(T, 10, step_mm=2.0, step_deg=2.0, symmetric_axis=axis)
    assert kept[0] == 10 and kept[-1] == len(T) - 1
    for a, b in zip(kept[:-2], kept[1:-1]):
        moved = np.linalg.norm(T[a, :3, 3] - T[b, :3, 3]) * 1e3
        turned = rotation_distance_deg(T[a, :3, :3], T[b, :3, :3], axis)
        assert moved >= 2.0 or turned >= 2.0
        # and nothing in between was already that far from the last kept one
        for c in range(a + 1, b):
            assert (np.linalg.norm(T[a, :3, 3] - T[c, :3, 3]) * 1e3 < 2.0
                    and rotation_distance_deg(T[a, :3, :3], T[c, :3, :3], axis) < 2.0)


def test_a_spin_about_the_symmetry_axis_is_no_sub_goal():
    T = np.repeat(np.eye(4)[None], 50, axis=0)
    T[:, :3, :3] = Rotation.from_euler("z", np.linspace(0, 90, 50)[:, None], degrees=True).as_matrix()
    assert discretise(T, 0, step_mm=2, step_deg=2, symmetric_axis=True) == [0, 49]
    assert len(discretise(T, 0, step_mm=2, step_deg=2, symmetric_axis=False)) == 26  # 1.84 deg a step


def test_the_keypose_sits_at_the_configured_distance():
    box = trimesh.creation.box((0.05, 0.05, 0.02))
    box.apply_translation((0, 0, 0.01))  # a receptacle standing on z = 0
    dist = ReceptacleDistance(box)
    cube = trimesh.creation.box((0.01, 0.01, 0.01)).vertices  # the object's model points
    T = np.repeat(np.eye(4)[None], 300, axis=0)
    T[:, 2, 3] = np.linspace(0.2, 0.03, 300)  # its centre comes down onto the top at 0.02
    for d in (0.05, 0.03):
        k = keypose_index(T, cube, dist, d)
        gap = lambda i: T[i, 2, 3] - 0.005 - 0.02  # noqa: E731
        assert gap(k) <= d < gap(k - 1)
    assert dist(np.array([[0.0, 0.0, 0.01]]))[0] < 0 < dist(np.array([[0.0, 0.0, 0.03]]))[0]
