import numpy as np
import torch

from yodo.baselines.don.loss import contrastive_loss


def _points(n=200, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3))


def test_the_loss_is_zero_for_a_perfect_descriptor_and_positive_for_a_constant_one():
    pts = _points()
    # Crop b holds crop a's points in another order: pixel i of a is pixel perm[i] of b.
    perm = np.random.default_rng(1).permutation(len(pts))
    b_pts = np.empty_like(pts)
    b_pts[perm] = pts
    ma, mb = np.arange(50), perm[:50]
    rng = np.random.default_rng(2)
    na, nb = rng.integers(0, len(pts), 400), rng.integers(0, len(pts), 400)
    far = np.linalg.norm(pts[na] - b_pts[nb], axis=1) > 0.2
    na, nb = na[far], nb[far]
    margin = 0.5
    # A perfect descriptor: equal at matches, at least the margin apart at non-matches.
    scale = margin / 0.2
    da, db = (torch.tensor(x.T * scale) for x in (pts, b_pts))
    out = contrastive_loss(da, db, ma, mb, na, nb, margin)
    assert float(out["loss"]) == 0.0
    const = torch.ones_like(da)
    out = contrastive_loss(const, const, ma, mb, na, nb, margin)
    assert float(out["match"]) == 0.0 and abs(float(out["nonmatch"]) - margin ** 2) < 1e-5


def test_the_loss_pulls_matches_together_and_pushes_non_matches_apart():
    da = torch.zeros(3, 4, requires_grad=True)
    db = torch.tensor([[0.1, 0.0, 0.0, 1.0], [0.0] * 4, [0.0] * 4])
    out = contrastive_loss(da, db, [0], [0], [1], [2], 0.5)
    out["loss"].backward()
    assert da.grad[0, 0] < 0  # towards its match at 0.1
    assert abs(float(out["nonmatch"].detach()) - 0.25) < 1e-5  # pixels 1 and 2 coincide: the whole margin
