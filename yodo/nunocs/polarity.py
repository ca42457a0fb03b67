"""Which end is up: a second, canonicalised stage after the 9D fit.

The NUNOCS Net sees the cloud in the camera frame, rotated at random, and pools one global
feature; the only sign of which end of a cell is its top is the terminal nub, 1-3 % of a view's
points, and the net turned the axis over on ~43 % of the battery test views (chance: 50 %). Once
the fit has put the box's axis in place the question is local and easy to pose: in the fitted box
frame, is the nub at +z or at -z? This stage answers it by comparing the two ends of the box:
one small PointNet scores the points near each end (their radius from the axis and their depth
below the end, the category's symmetry about z making the angle redundant), and the end that
scores higher is the top (``PolarityNet``).

Training (inside ``train-nunocs``, on the same training shards) uses the ground-truth box pose
perturbed by errors of the size the fit makes (a rotation, a shift, an extent error) and turned
over at random; the label is whether it was turned over. Instances that are flip-symmetric
(``symmetry.flip`` in the assets manifest: a gear without a hub) have no up and are left out;
a category whose every instance is flip-symmetric gets no polarity stage.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
from torch import nn

from yodo.geometry.similarity import random_rotations
from yodo.nunocs.configuration_nunocs import NunocsConfig

# Features are metric where the nub is (its height is 0.4-1.6 mm): depths below the end in units
# of END_DEPTH_SCALE_M, radii in units of R_SCALE_M, so they enter the net at about unit size.
R_SCALE_M = 0.02
END_DEPTH_SCALE_M = 0.005
END_FRACTION = 0.25  # an end is the points within this fraction of the box length of its face
FLIP = np.diag([1.0, -1.0, -1.0])  # the half turn about the box's x axis


def end_features(points: np.ndarray, R: np.ndarray, t: np.ndarray, extents: np.ndarray, k: int,
                 rng: np.random.Generator) -> np.ndarray:
    """Clouds (B, N, 3), camera frame, and box poses (B, 3, 3), (B, 3), (B, 3) -> (B, 2, k, 5)
    float32: for the box's top end (+z) and its bottom end (-z), ``k`` points drawn from those
    within END_FRACTION of the box length of that face, each as (radius / extent, radius,
    depth below the face, depth below the end's highest point, 1), metric ones scaled; an end
    without points is all zeros (the last feature says which rows are real)."""
    q = np.einsum("bnj,bjk->bnk", points - t[:, None, :], R)
    b = len(q)
    radius = np.hypot(q[..., 0], q[..., 1])
    out = np.zeros((b, 2, k, 5), dtype=np.float32)
    for i in range(b):
        half = extents[i, 2] / 2.0
        for e, sign in enumerate((1.0, -1.0)):
            h = sign * q[i, :, 2]  # height towards this end
            sel = np.nonzero(h > half * (1.0 - 2.0 * END_FRACTION))[0]
            if len(sel) == 0:
                continue
            sel = rng.choice(sel, k, replace=len(sel) < k)
            r = radius[i, sel]
            out[i, e, :, 0] = r / (extents[i, :2].mean() / 2.0)
            out[i, e, :, 1] = r / R_SCALE_M
            out[i, e, :, 2] = (half - h[sel]) / END_DEPTH_SCALE_M
            out[i, e, :, 3] = (h[sel].max() - h[sel]) / END_DEPTH_SCALE_M
            out[i, e, :, 4] = 1.0
    return out


class PolarityNet(nn.Module):
    """(B, 2, k, 5) end features (top end, bottom end) -> (B,) logit that the box is upside down.

    One PointNet scores each end on how much it looks like the top (the nub end); the logit is
    score(bottom) - score(top). Swapping the ends, which is what turning the box over does,
    negates it exactly: the net cannot prefer a side, it can only compare the two.
    """

    def __init__(self, widths: list[int]):
        super().__init__()
        layers, c = [], 5
        for w in widths:
            layers += [nn.Conv1d(c, w, 1, bias=False), nn.BatchNorm1d(w), nn.ReLU()]
            c = w
        self.point = nn.Sequential(*layers)
        # Max and mean pooled: the nub is a max-type feature, the shape of an end face a mean-type one.
        self.score = nn.Sequential(nn.Linear(2 * c, 64), nn.ReLU(), nn.Linear(64, 1))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        b, _, k, c = f.shape
        h = self.point(f.reshape(2 * b, k, c).transpose(1, 2))
        score = self.score(torch.cat([h.max(-1).values, h.mean(-1)], dim=1)).reshape(b, 2)
        return score[:, 1] - score[:, 0]


def perturbed_boxes(camera_T_nunocs: np.ndarray, extents: np.ndarray, rng: np.random.Generator,
                    cfg: NunocsConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ground-truth boxes (B, 4, 4), (B, 3) -> estimates with fit-sized errors, half of them
    turned over: (R (B, 3, 3), t (B, 3), extents (B, 3), upside_down (B,) bool)."""
    b = len(camera_T_nunocs)
    T = np.asarray(camera_T_nunocs, dtype=np.float64)
    R = T[:, :3, :3] @ random_rotations(rng, b, cfg.polarity_perturb_deg)
    t = T[:, :3, 3] + rng.normal(size=(b, 3)) * (cfg.polarity_perturb_m / math.sqrt(3.0))
    ext = np.asarray(extents, dtype=np.float64) * (1.0 + rng.normal(size=(b, 3)) * cfg.polarity_perturb_extent_pct / 100)
    upside_down = rng.random(b) < 0.5
    R[upside_down] = R[upside_down] @ FLIP
    return R, t, np.abs(ext).clip(1e-4), upside_down


def train_polarity(ds, ids: np.ndarray, val_ids: np.ndarray, has_up: np.ndarray, cfg: NunocsConfig,
                   rng: np.random.Generator, device, console) -> tuple[PolarityNet | None, dict]:
    """Train the stage on the samples of ``ids`` whose instance has an up (``has_up[instance]``).
    Returns (net or None when no instance has an up, a log dict)."""
    ids, val_ids = (np.asarray(i, dtype=np.int64) for i in (ids, val_ids))
    ids, val_ids = ids[has_up[ds.instance_of(ids)]], val_ids[has_up[ds.instance_of(val_ids)]]
    if not cfg.polarity or len(ids) < 2:
        return None, {"trained": False, "reason": "disabled" if not cfg.polarity else "no instance has an up"}
    net = PolarityNet(list(cfg.polarity_widths)).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.polarity_lr)
    epochs, t0 = [], time.perf_counter()
    for epoch in range(cfg.polarity_epochs):
        net.train()
        tot = seen = 0
        t_ep = time.perf_counter()
        for batch in ds.iter_batches(ids, cfg.batch_size, rng, cfg.polarity_points, window=cfg.shuffle_window,
                                     min_batch=2):
            R, t, ext, flipped = perturbed_boxes(batch["camera_T_nunocs"], batch["extents"], rng, cfg)
            f = torch.from_numpy(end_features(batch["points"].astype(np.float64), R, t, ext,
                                              cfg.polarity_end_points, rng)).to(device)
            loss = nn.functional.binary_cross_entropy_with_logits(
                net(f), torch.from_numpy(flipped.astype(np.float32)).to(device))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            tot += float(loss.detach()) * len(f)
            seen += len(f)
        rec = {"epoch": epoch + 1, "loss": tot / max(seen, 1), "seconds": round(time.perf_counter() - t_ep, 2)}
        acc = accuracy(net, ds, val_ids, cfg, device)
        if acc is not None:
            rec["val_accuracy"] = acc
        epochs.append(rec)
        console.print(f"polarity epoch {epoch + 1}/{cfg.polarity_epochs}  loss {rec['loss']:.4f}"
                      + (f"  val accuracy {acc:.3f}" if acc is not None else ""))
    net.eval()
    return net, {"trained": True, "samples": int(len(ids)), "seconds": round(time.perf_counter() - t0, 2),
                 "epochs": epochs}


@torch.no_grad()
def accuracy(net: PolarityNet, ds, ids: np.ndarray, cfg: NunocsConfig, device) -> float | None:
    """Fraction of ``ids`` samples whose perturbed, randomly turned box the net calls right (a
    fixed seed, so epochs are comparable)."""
    if len(ids) == 0:
        return None
    net.eval()
    rng = np.random.default_rng(12345)
    right = n = 0
    for batch in ds.iter_batches(ids, cfg.batch_size, None, cfg.polarity_points, window=cfg.shuffle_window):
        R, t, ext, flipped = perturbed_boxes(batch["camera_T_nunocs"], batch["extents"], rng, cfg)
        f = end_features(batch["points"].astype(np.float64), R, t, ext, cfg.polarity_end_points, rng)
        logit = net(torch.from_numpy(f).to(device))
        right += int(((logit.cpu().numpy() > 0) == flipped).sum())
        n += len(flipped)
    return right / n


@torch.no_grad()
def upside_down_probability(net: PolarityNet, points: np.ndarray, R: np.ndarray, t: np.ndarray,
                            extents: np.ndarray, end_points: int) -> float:
    """P(the box (R, t, extents) is upside down) for one cloud (N, 3), camera frame (the ends'
    points drawn with a fixed seed: the same cloud, the same answer)."""
    f = end_features(np.asarray(points, dtype=np.float64)[None], R[None], t[None], np.asarray(extents)[None],
                     end_points, np.random.default_rng(0))
    f = torch.from_numpy(f)
    dev = next(net.parameters()).device
    return float(torch.sigmoid(net(f.to(dev)))[0])
