"""Closed-form Umeyama similarity fit."""

import numpy as np
from scipy.spatial.transform import Rotation
import pytest

from yodo.errors import YodoError
from yodo.geometry.similarity import DegenerateFitError, apply_sim3, sim3_matrix, umeyama


def _rot(rng):
    return Rotation.random(random_state=rng).as_matrix()


@pytest.mark.parametrize("seed", range(5))
def test_recovers_a_known_sim3_exactly(seed):
    rng = np.random.default_rng(seed)
    src = rng.normal(size=(50, 3)) * [1.0, 0.3, 0.1]
    c, R, t = rng.uniform(0.01, 5.0), _rot(rng), rng.normal(size=3)
    dst = apply_sim3(c, R, t, src)
    c2, R2, t2 = umeyama(src, dst)
    assert abs(c2 - c) < 1e-9
    assert np.abs(R2 - R).max() < 1e-9
    assert np.abs(t2 - t).max() < 1e-9
    assert abs(np.linalg.det(R2) - 1) < 1e-9
    assert np.abs(sim3_matrix(c2, R2, t2) @ np.r_[src[0], 1] - np.r_[dst[0], 1]).max() < 1e-9


def test_rigid_fit_and_weights():
    rng = np.random.default_rng(7)
    src = rng.normal(size=(30, 3))
    R, t = _rot(rng), rng.normal(size=3)
    c, R2, t2 = umeyama(src, src @ R.T + t, with_scale=False)
    assert c == 1.0 and np.abs(R2 - R).max() < 1e-9 and np.abs(t2 - t).max() < 1e-9
    # heavy outliers with zero weight do not move the fit
    dst = apply_sim3(2.0, R, t, src)
    dst[:5] += 10.0
    w = np.ones(30)
    w[:5] = 0.0
    c3, R3, t3 = umeyama(src, dst, weights=w)
    assert abs(c3 - 2.0) < 1e-9 and np.abs(R3 - R).max() < 1e-9 and np.abs(t3 - t).max() < 1e-9


def test_never_returns_a_reflection():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(40, 3))
    c, R, t = umeyama(src, src * [1, 1, -1])  # a mirror image: best proper rotation instead
    assert abs(np.linalg.det(R) - 1) < 1e-9 and c > 0


@pytest.mark.parametrize("src", [
    np.zeros((2, 3)),  # too few
    np.zeros((10, 3)),  # no spread
    np.c_[np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)],  # collinear
    np.r_[np.full((1, 3), np.nan), np.eye(3)],  # non-finite
])
def test_degenerate_inputs_raise(src):
    with pytest.raises(DegenerateFitError):
        umeyama(src, src + 1.0)
    assert issubclass(DegenerateFitError, YodoError)


def test_shape_mismatch_is_a_value_error():
    with pytest.raises(ValueError):
        umeyama(np.zeros((5, 3)), np.zeros((6, 3)))


def test_symmetric_scale_agrees_on_exact_data_and_is_reversible():
    rng = np.random.default_rng(11)
    src = rng.normal(size=(40, 3))
    c, R, t = 0.3, _rot(rng), rng.normal(size=3)
    dst = apply_sim3(c, R, t, src)
    c2, R2, t2 = umeyama(src, dst, scale_mode="symmetric")
    assert abs(c2 - c) < 1e-9 and np.abs(R2 - R).max() < 1e-9 and np.abs(t2 - t).max() < 1e-9
    noisy = src + rng.normal(size=src.shape) * 0.3  # noise on src shrinks the least-squares scale
    c_ls, _, _ = umeyama(noisy, dst)
    c_sym, _, _ = umeyama(noisy, dst, scale_mode="symmetric")
    c_rev, _, _ = umeyama(dst, noisy, scale_mode="symmetric")
    assert c_ls < c_sym and abs(c_sym * c_rev - 1) < 1e-12
    with pytest.raises(ValueError):
        umeyama(src, dst, scale_mode="nope")
