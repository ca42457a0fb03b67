"""The NUNOCS Net loss: L = lambda1 * L_NUNOCS + lambda2 * L_s (the paper, Sec. IV-A).

L_NUNOCS = min over the symmetry transforms Q of the cross-entropy between the net's per-axis bin
distributions and the Q-transformed label bins, summed over points and axes (or averaged,
``point_reduction="mean"``). Q holds the category's K rotations about the NUNOCS z axis through
the box centre, i.e. about (0.5, 0.5) in normalised x, y, and, per sample, for an instance that is
flip-symmetric (its assets manifest entry, ``symmetry.flip``), those rotations composed with the
half turn about x. A rotation changes only the x, y labels, so the log-softmax is computed once and
gathered at the K rotated label bins in one vectorised ``gather``; the z term is shared by all K.
For ``head="regression"`` the same min over Q is taken of an L1 / L2 coordinate loss.
L_s = ||s - s_bar||_2 with s = (1, alpha, beta).
"""

from __future__ import annotations

import math

import torch

from yodo.errors import ConfigError
from yodo.nunocs.configuration_nunocs import NunocsConfig


def symmetry_rotations(symmetry: dict | None, enabled: bool = True, dtype=torch.float32) -> torch.Tensor:
    """(K, 2, 2) rotations of normalised x, y about (0.5, 0.5); K = 1 (identity) when disabled.

    ``symmetry`` is the manifest entry: {"type": "rotation_z", "axis": [0, 0, 1], "step_deg": 5.0,
    "order": 72}, or {"type": "none"} / None for an asymmetric category.
    """
    if not enabled or not symmetry or symmetry.get("type", "none") == "none":
        return torch.eye(2, dtype=dtype)[None]
    if symmetry.get("type") != "rotation_z":
        raise ConfigError("symmetry.type", f"unsupported symmetry type {symmetry.get('type')!r}")
    axis = [float(a) for a in symmetry.get("axis", [0.0, 0.0, 1.0])]
    if axis != [0.0, 0.0, 1.0]:
        raise ConfigError("symmetry.axis", f"NUNOCS symmetry axis must be z = [0, 0, 1], got {axis}")
    step = float(symmetry.get("step_deg", 0.0))
    order = int(symmetry.get("order", round(360.0 / step) if step > 0 else 0))
    if step <= 0 or order < 1 or abs(order * step - 360.0) > 1e-6:
        raise ConfigError("symmetry.step_deg", f"step_deg * order must be 360, got {step} x {order}")
    ang = torch.arange(order, dtype=torch.float64) * math.radians(step)
    c, s = torch.cos(ang), torch.sin(ang)
    rots = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)  # (K, 2, 2)
    return rots.to(dtype)


def rotate_labels_xy(labels: torch.Tensor, rots: torch.Tensor) -> torch.Tensor:
    """labels (B, N, 3) -> rotated x, y labels (B, N, 2, K), clamped to [0, 1]."""
    xy = labels[..., :2] - 0.5
    out = torch.einsum("kij,bnj->bnik", rots.to(labels), xy) + 0.5
    return out.clamp(0.0, 1.0)


def flip_labels(labels: torch.Tensor) -> torch.Tensor:
    """The half turn about the box's x axis through its centre: (x, y, z) -> (x, 1 - y, 1 - z).
    Composed with the rotations about z it gives every half turn about an in-plane axis."""
    return torch.stack([labels[..., 0], 1.0 - labels[..., 1], 1.0 - labels[..., 2]], dim=-1)


def label_bins(u: torch.Tensor, bins: int) -> torch.Tensor:
    return (u * bins).floor().long().clamp(0, bins - 1)


def _min_over_q(loss_xy_z, labels: torch.Tensor, rots: torch.Tensor, flip: torch.Tensor | None,
                reduction: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample min over Q of a loss, and the minimising transform's index: 0..K-1 the rotations,
    K..2K-1 (samples with ``flip`` set only) the rotations composed with the flip.

    ``loss_xy_z(xy (B, N, 2, K), z (B, N))`` -> (xy part (B, K), z part (B,)): the z label is the
    same for all K rotations, so its term is computed once per flip state.
    """
    lxy, lz = loss_xy_z(rotate_labels_xy(labels, rots), labels[..., 2])
    per = lxy + lz[:, None]
    if flip is not None and bool(flip.any()):
        flipped = flip_labels(labels)
        fxy, fz = loss_xy_z(rotate_labels_xy(flipped, rots), flipped[..., 2])
        per = torch.cat([per, (fxy + fz[:, None]).masked_fill(~flip[:, None], math.inf)], dim=1)
    if reduction == "mean":
        per = per / (3 * labels.shape[1])
    return per.min(dim=1)


def nunocs_bins_loss(logits: torch.Tensor, labels: torch.Tensor, rots: torch.Tensor, reduction: str = "sum",
                     *, flip: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample min-over-Q cross-entropy (B,) and the minimising transform's index (B,).
    ``flip`` (B,) bool: the samples whose instance is flip-symmetric (None: none is)."""
    nb = logits.shape[-1]
    logp = torch.log_softmax(logits, dim=-1)  # (B, N, 3, nb)

    def cross_entropy(xy, z):
        lz = -torch.gather(logp[..., 2, :], -1, label_bins(z, nb)[..., None])[..., 0].sum(dim=1)
        return -torch.gather(logp[..., :2, :], -1, label_bins(xy, nb)).sum(dim=(1, 2)), lz

    return _min_over_q(cross_entropy, labels, rots, flip, reduction)


def nunocs_regression_loss(coords: torch.Tensor, labels: torch.Tensor, rots: torch.Tensor,
                           kind: str = "l1", reduction: str = "sum", *,
                           flip: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample min-over-Q L1 / L2 coordinate loss (B,) and the minimising index (B,)."""
    def err(d):
        return d.abs() if kind == "l1" else d * d

    def coordinate_error(xy, z):
        return err(coords[..., :2, None] - xy).sum(dim=(1, 2)), err(coords[..., 2] - z).sum(dim=1)

    return _min_over_q(coordinate_error, labels, rots, flip, reduction)


def scale_loss(scale: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """||s - s_bar||_2 per sample (B,)."""
    return (scale - target).norm(dim=-1)


def nunocs_loss(out: dict[str, torch.Tensor], labels: torch.Tensor, scale_target: torch.Tensor,
                rots: torch.Tensor, cfg: NunocsConfig, flip: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """The batch loss (mean over samples) and its parts: {"loss", "nunocs", "scale", "sym_index"}.
    ``flip`` (B,) bool marks the samples whose instance is flip-symmetric; it is ignored (identity
    only) with ``symmetric_loss=false``, like the rotations."""
    flip = flip if cfg.symmetric_loss else None
    if "logits" in out:
        ln, k = nunocs_bins_loss(out["logits"], labels, rots, cfg.point_reduction, flip=flip)
    else:
        ln, k = nunocs_regression_loss(out["coords"], labels, rots, cfg.regression_loss, cfg.point_reduction,
                                       flip=flip)
    ls = scale_loss(out["scale"], scale_target)
    ln, ls = ln.mean(), ls.mean()
    return {"loss": cfg.lambda_nunocs * ln + cfg.lambda_scale * ls, "nunocs": ln, "scale": ls, "sym_index": k}
