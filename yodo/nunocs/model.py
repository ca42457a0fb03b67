"""NUNOCS Net: a PointNet segmentation net on the segmented cloud, plus a scale branch.

    points (B, N, 3), camera frame, metres
      -> normalise: x = (p - mean(p)) / r, r = median_i ||p_i - mean(p)|| (if normalize_radius)
      -> shared per-point MLP  point_widths (e.g. 64-128-1024), BatchNorm + ReLU
      -> global feature g = max over points of the last layer
      -> per-point head on [local feature (first layer), g], head_widths (e.g. 512-256-128)
           head="bins":       logits (B, N, 3, bins)  (classification per axis, the paper)
           head="regression": coords (B, N, 3)        (the ablation)
      -> scale branch on g, scale_widths (e.g. 256-128) -> (log alpha, log beta); s = (1, alpha, beta)

The first head layer acts on the concatenation [local, g]; it is computed as
``W_l local + W_g g`` (identical maths) so the 1024-wide global part costs one matmul per cloud
instead of one per point. The normalisation only changes what the net sees; NUNOCS coordinates
are scale- and translation-free, and the pose is fitted to the raw points (see infer.py).
"""

from __future__ import annotations

import torch
from torch import nn

from yodo.nunocs.configuration_nunocs import NunocsConfig


def normalize_cloud(points: torch.Tensor, use_radius: bool = True) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B, N, 3) -> (normalised points, centre (B, 3), radius (B,)). radius is 1 when unused."""
    center = points.mean(dim=1)
    x = points - center[:, None, :]
    if use_radius:
        radius = x.norm(dim=-1).median(dim=1).values.clamp_min(1e-6)
        x = x / radius[:, None, None]
    else:
        radius = torch.ones(points.shape[0], dtype=points.dtype, device=points.device)
    return x, center, radius


class _Block(nn.Module):
    """Linear + (BatchNorm over all leading dims) + ReLU on (..., C_in) tensors."""

    def __init__(self, c_in: int, c_out: int, norm: str, linear: bool = True):
        super().__init__()
        self.lin = nn.Linear(c_in, c_out, bias=norm != "batch") if linear else None
        self.bn = nn.BatchNorm1d(c_out) if norm == "batch" else None

    def post(self, y: torch.Tensor) -> torch.Tensor:
        if self.bn is not None:
            shape = y.shape
            y = self.bn(y.reshape(-1, shape[-1])).reshape(shape)
        return torch.relu(y)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.post(self.lin(x))


class NunocsNet(nn.Module):
    def __init__(self, cfg: NunocsConfig):
        super().__init__()
        self.cfg = cfg
        widths = [3, *cfg.point_widths]
        self.encoder = nn.ModuleList(_Block(a, b, cfg.norm) for a, b in zip(widths[:-1], widths[1:]))
        c_local, c_global = cfg.point_widths[0], cfg.point_widths[-1]
        h = list(cfg.head_widths)
        self.head_local = nn.Linear(c_local, h[0], bias=cfg.norm != "batch")
        self.head_global = nn.Linear(c_global, h[0], bias=False)
        self.head_first = _Block(h[0], h[0], cfg.norm, linear=False)  # norm + ReLU of the split layer
        self.head = nn.ModuleList(_Block(a, b, cfg.norm) for a, b in zip(h[:-1], h[1:]))
        n_out = 3 * cfg.bins if cfg.head == "bins" else 3
        self.out = nn.Linear(h[-1], n_out)
        s = [c_global, *cfg.scale_widths]
        self.scale_mlp = nn.ModuleList(_Block(a, b, cfg.norm) for a, b in zip(s[:-1], s[1:]))
        self.scale_out = nn.Linear(s[-1], 2)
        nn.init.zeros_(self.scale_out.weight)
        nn.init.zeros_(self.scale_out.bias)  # s = (1, 1, 1) at initialisation

    def forward(self, points: torch.Tensor) -> dict[str, torch.Tensor]:
        """points (B, N, 3) raw -> {"logits" (B,N,3,bins) | "coords" (B,N,3), "scale" (B,3)}."""
        x, _, _ = normalize_cloud(points, self.cfg.normalize_radius)
        local = None
        for i, block in enumerate(self.encoder):
            x = block(x)
            if i == 0:
                local = x
        g = x.max(dim=1).values  # (B, C_global)
        y = self.head_local(local) + self.head_global(g)[:, None, :]
        y = self.head_first.post(y)
        for block in self.head:
            y = block(y)
        y = self.out(y)
        b, n = points.shape[:2]
        result = {}
        if self.cfg.head == "bins":
            result["logits"] = y.reshape(b, n, 3, self.cfg.bins)
        else:
            result["coords"] = y + 0.5
        z = g
        for block in self.scale_mlp:
            z = block(z)
        log_ab = self.scale_out(z).clamp(-8.0, 8.0)
        result["scale"] = torch.cat([torch.ones_like(log_ab[:, :1]), log_ab.exp()], dim=1)
        return result

    @torch.no_grad()
    def predict_coords(self, out: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Decode the net's output to NUNOCS coordinates (B, N, 3) in [0, 1] and a per-point
        confidence (B, N) (the mean over axes of the max bin probability; 1 for regression)."""
        if "coords" in out:
            c = out["coords"].clamp(0.0, 1.0)
            return c, torch.ones(c.shape[:2], dtype=c.dtype, device=c.device)
        return decode_bins(out["logits"], self.cfg.decode, self.cfg.decode_window)


def bin_centers(bins: int, device=None, dtype=torch.float32) -> torch.Tensor:
    return (torch.arange(bins, device=device, dtype=dtype) + 0.5) / bins


def decode_bins(logits: torch.Tensor, mode: str = "window", window: int = 3) -> tuple[torch.Tensor, torch.Tensor]:
    """Logits (..., 3, B) -> coordinates (..., 3) and confidence (...).

    argmax: the centre of the most likely bin (quantised to 1/B).
    expectation: the softmax-weighted mean of the bin centres (biased to 0.5 when the distribution
      is spread or multi-modal, e.g. around a symmetry axis).
    window: the softmax-weighted mean over the bins within +-window of the argmax: sub-bin
      precision without the pull of far-away modes. The default.
    """
    nb = logits.shape[-1]
    prob = torch.softmax(logits, dim=-1)
    conf = prob.max(dim=-1).values.mean(dim=-1)
    centers = bin_centers(nb, logits.device, logits.dtype)
    if mode == "expectation":
        return (prob * centers).sum(-1), conf
    idx = prob.argmax(dim=-1)
    if mode == "argmax":
        return centers[idx], conf
    offs = torch.arange(-window, window + 1, device=logits.device)
    nbr = (idx[..., None] + offs).clamp(0, nb - 1)  # (..., 3, 2w+1); clamped repeats get 0 weight below
    valid = ((idx[..., None] + offs) >= 0) & ((idx[..., None] + offs) < nb)
    p = torch.gather(prob, -1, nbr) * valid
    return (p * centers[nbr]).sum(-1) / p.sum(-1).clamp_min(1e-12), conf


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
