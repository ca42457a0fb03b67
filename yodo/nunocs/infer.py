"""NUNOCS inference: segmented cloud (camera frame) -> 9D pose (R, t, 3D extents) + per-point NUNOCS.

1. Drop non-finite points; fewer than ``min_points`` left -> NunocsInputError. Clouds larger than
   ``max_points`` (0: the training ``points``) are subsampled deterministically
   (``NunocsPose.indices`` says which input rows the returned points and NUNOCS coordinates are).
2. The net predicts P_C and s = (1, alpha, beta). P_C from the bins by the "window" decode (the
   softmax expectation within +-3 bins of the argmax: sub-bin precision, and unlike the full
   expectation never pulled towards 0.5 by a second mode; "argmax" and "expectation" are options).
3. Closed-form Umeyama of ``s * (P_C - 0.5)`` onto the raw observed points: p ~ c R (s * (u - 0.5)) + t.
   The scale c is Horn's symmetric sqrt(var(p) / var(src)) by default (``fit_scale``), as the
   least-squares one shrinks with the prediction noise; ``fit_scale=umeyama`` is the paper's.
   Since NUNOCS is p_box = (u - 0.5) * extents, the box extents are c * s (metres) and
   camera_T_nunocs = [R | t]. The net's input normalisation (centre, radius) never enters the
   fit, so there is nothing to undo.
4. With ``consistent_axis`` (the default), z is decoded again without its sign, from the bins of z
   and 1 - z added together; each point takes the side of the fitted box's mid-plane it lies on,
   and the fit is redone (CONSISTENT_AXIS_REFITS times). Where a view does not show which end is
   up the z bins have two modes, u and 1 - u, and points decoded one by one mix them, which tilts
   the axis. The last fit is then kept or turned over, whichever the net's z output agrees with
   more: one decision for the whole cloud instead of one per point.
5. With a polarity stage in the checkpoint (polarity.py; categories with an up), the up/down
   decision is its: the whole cloud (up to ``polarity_points``) in the fitted box frame, turned
   over where it says the box is upside down.

Only ever gets a segmented point cloud: no simulator import here (tests/test_import_boundary.py).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from yodo.errors import ArtifactError, YodoError
from yodo.geometry.similarity import DegenerateFitError, umeyama
from yodo.nunocs.configuration_nunocs import NunocsConfig, nunocs_from_dict
from yodo.nunocs.model import NunocsNet, decode_bins
from yodo.nunocs.polarity import FLIP, PolarityNet, upside_down_probability

RULE = "train_nunocs"
CONSISTENT_AXIS_REFITS = 3  # on battery test views the axis settles after two


class NunocsInputError(YodoError):
    """The cloud handed to NUNOCS inference is unusable (empty, too small, wrong shape)."""


class NunocsFitError(YodoError):
    """The predicted NUNOCS coordinates admit no unique similarity fit."""


@dataclass
class NunocsModel:
    net: NunocsNet
    cfg: NunocsConfig
    category: str
    symmetry: dict
    path: Path | None = None
    meta: dict = field(default_factory=dict)
    polarity: PolarityNet | None = None  # the up/down stage; None for a category without an up


@dataclass
class NunocsPose:
    R: np.ndarray  # (3, 3) rotation of the NUNOCS box frame in the camera frame
    t: np.ndarray  # (3,) box centre in the camera frame, metres
    scale: np.ndarray  # (3,) box extents in metres, c * s
    s: np.ndarray  # (3,) predicted ratios (1, alpha, beta)
    c: float  # the fitted uniform scale (= extents[0], metres)
    camera_T_nunocs: np.ndarray  # (4, 4) [R | t]
    nunocs: np.ndarray  # (M, 3) predicted NUNOCS coordinates in [0, 1] of `points`
    points: np.ndarray  # (M, 3) the points used, camera frame
    indices: np.ndarray  # (M,) their rows in the input cloud
    confidence: np.ndarray  # (M,) mean over axes of the max bin probability (1 for regression)
    residual_rms: float  # RMS distance (m) of the fitted model points to the observed ones
    # The polarity stage's P(the box as fitted was upside down), before it turned it over where
    # that was > 0.5; None without the stage.
    upside_down_p: float | None = None

    @property
    def extents(self) -> np.ndarray:
        return self.scale


def load_model(path: str | Path, device: str = "cpu") -> NunocsModel:
    """Load ``model.pt`` written by train-nunocs; missing/corrupt -> ArtifactError naming the rule."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing checkpoint {path} (produced by rule '{RULE}')")
    try:
        blob = torch.load(path, map_location=device, weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != "yodo-nunocs":
            raise ValueError("not a yodo-nunocs checkpoint")
        cfg = nunocs_from_dict(blob["config"])
        net = NunocsNet(cfg)
        net.load_state_dict(blob["state_dict"])
        polarity = None
        if blob.get("polarity_state_dict") is not None:
            polarity = PolarityNet(list(cfg.polarity_widths))
            polarity.load_state_dict(blob["polarity_state_dict"])
            polarity.to(device).eval()
    except YodoError as e:
        raise ArtifactError(f"corrupt checkpoint {path}: {e} (rerun rule '{RULE}')") from e
    except Exception as e:  # unpickling / shape / key errors all mean the same thing to a user
        first = (str(e).strip().splitlines() or [""])[0]
        raise ArtifactError(f"corrupt checkpoint {path}: {type(e).__name__}: {first} (rerun rule '{RULE}')") from e
    net.to(device).eval()
    meta = {k: v for k, v in blob.items() if k not in ("state_dict", "config", "polarity_state_dict")}
    return NunocsModel(net, cfg, str(blob.get("category")), dict(blob.get("symmetry") or {}), path, meta, polarity)


def as_model(net: NunocsNet, category: str = "", symmetry: dict | None = None,
             polarity: PolarityNet | None = None) -> NunocsModel:
    """Wrap an in-memory net (e.g. right after training) for ``predict``."""
    return NunocsModel(net, net.cfg, category, symmetry or {}, polarity=polarity)


def _turned_over(u: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same box turned over: a half turn about its x axis, in NUNOCS and in the pose."""
    return np.c_[u[:, 0], 1.0 - u[:, 1], 1.0 - u[:, 2]], rot @ FLIP


def _clean(cloud, cfg: NunocsConfig, limit: int = 0) -> tuple[np.ndarray, np.ndarray]:
    try:
        pts = np.asarray(cloud, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise NunocsInputError(f"NUNOCS input is not a numeric (N, 3) array: {e}") from e
    if pts.size == 0:
        raise NunocsInputError("NUNOCS input cloud is empty")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise NunocsInputError(f"NUNOCS input must be an (N, 3) array, got shape {pts.shape}")
    idx = np.nonzero(np.isfinite(pts).all(axis=1))[0]
    if len(idx) < cfg.min_points:
        raise NunocsInputError(f"NUNOCS input has {len(idx)} finite points (of {len(pts)}); "
                               f"need at least {cfg.min_points}")
    limit = limit or cfg.max_points or cfg.points
    if len(idx) > limit:
        idx = np.sort(np.random.default_rng(0).choice(idx, limit, replace=False))
    return pts[idx], idx


def _fold_z(out: dict[str, torch.Tensor], cfg: NunocsConfig):
    """The net's z output read without its sign: (|z - 0.5| per point (N,), and ``agreement(z)``,
    how well the output agrees with per-point z values (the log-likelihood of their bins; the
    negative L1 distance for regression))."""
    if "coords" in out:
        z_net = out["coords"][0, :, 2].double().clamp(0.0, 1.0).cpu().numpy()
        return np.abs(z_net - 0.5), lambda z: -float(np.abs(z_net - z).sum())
    logp = torch.log_softmax(out["logits"][0, :, 2].double(), dim=-1).cpu()  # (N, bins)
    nb = logp.shape[-1]
    upper = nb // 2
    # p(|z - 0.5| = d) adds the two bins mirrored about the centre; decoded over the upper half,
    # its bin j has the centre (upper + j + 0.5) / nb in z.
    folded = torch.logaddexp(logp, logp.flip(-1))[:, upper:]
    half, _ = decode_bins(folded[None, :, None, :], cfg.decode, cfg.decode_window)
    d = half[0, :, 0].numpy() * (nb - upper) / nb + upper / nb - 0.5
    rows = np.arange(len(d))
    return d, lambda z: float(logp.numpy()[rows, np.clip((z * nb).astype(np.int64), 0, nb - 1)].sum())


@torch.no_grad()
def polarity(model: NunocsModel, cloud, camera_T_box: np.ndarray, extents) -> float | None:
    """The polarity stage's P(the box at camera_T_box is upside down), for a cloud of the object
    (camera frame, metres) and a box pose (``predict`` passes its 9D fit's). None for a
    category without an up."""
    if model.polarity is None:
        return None
    view, _ = _clean(cloud, model.cfg, limit=model.cfg.polarity_points)
    T = np.asarray(camera_T_box, np.float64)
    return upside_down_probability(model.polarity, view, T[:3, :3], T[:3, 3], np.asarray(extents, np.float64),
                                   model.cfg.polarity_end_points)


@torch.no_grad()
def predict(model: NunocsModel, cloud) -> NunocsPose:
    """The 9D pose and per-point NUNOCS of one segmented cloud (camera frame, metres, any size)."""
    cfg = model.cfg
    pts, idx = _clean(cloud, cfg)
    net = model.net
    if net.training:
        net.eval()
    dev = next(net.parameters()).device
    out = net(torch.from_numpy(pts.astype(np.float32))[None].to(dev))
    coords, conf = net.predict_coords(out)
    u = coords[0].double().cpu().numpy()
    s = out["scale"][0].double().cpu().numpy()
    conf = conf[0].double().cpu().numpy()
    if not (np.isfinite(u).all() and np.isfinite(s).all() and (s > 0).all()):
        raise NunocsFitError("NUNOCS net produced non-finite coordinates or scales")

    def fit(u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        try:
            return umeyama(s * (u - 0.5), pts, with_scale=True, scale_mode=cfg.fit_scale)
        except DegenerateFitError as e:
            raise NunocsFitError(f"NUNOCS pose fit failed: {e}") from e

    c, rot, t = fit(u)
    if cfg.consistent_axis:
        d, agreement = _fold_z(out, cfg)
        for _ in range(CONSISTENT_AXIS_REFITS):
            above = ((pts - t) @ rot)[:, 2] >= 0  # the point's side of the fitted box's mid-plane
            u[:, 2] = 0.5 + np.where(above, d, -d)
            c, rot, t = fit(u)
        if agreement(1.0 - u[:, 2]) > agreement(u[:, 2]):
            u, rot = _turned_over(u, rot)
    fitted = np.eye(4)
    fitted[:3, :3], fitted[:3, 3] = rot, t
    upside_down_p = polarity(model, cloud, fitted, c * s)
    if upside_down_p is not None and upside_down_p > 0.5:
        u, rot = _turned_over(u, rot)
    src = s * (u - 0.5)
    resid = pts - (c * src @ rot.T + t)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot, t
    return NunocsPose(R=rot, t=t, scale=c * s, s=s, c=c, camera_T_nunocs=T, nunocs=u, points=pts, indices=idx,
                      confidence=conf, residual_rms=float(np.sqrt((resid ** 2).sum(1).mean())),
                      upside_down_p=upside_down_p)


def benchmark(model: NunocsModel, clouds, *, warmup: int = 2, threads: int = 1) -> float:
    """Median wall ms per cloud of ``predict`` (net + decode + fit) on ``threads`` torch threads."""
    clouds = list(clouds)
    if not clouds:
        raise NunocsInputError("benchmark needs at least one cloud")
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        for i in range(warmup):
            predict(model, clouds[i % len(clouds)])
        times = []
        for cloud in clouds:
            t0 = time.perf_counter()
            predict(model, cloud)
            times.append((time.perf_counter() - t0) * 1e3)
        return statistics.median(times)
    finally:
        torch.set_num_threads(old)
