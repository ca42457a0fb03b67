"""What the baselines' two crop networks share (kPAM's keypoint net, DON's descriptor net): the
input encoding of a crop (gray, depth relative to the object, the segment) and a small
encoder-decoder over it, at a CPU size.

The trunk: a stem, stride-2 stages of ``widths``, then back up (nearest upsampling plus the
encoder's map at that scale) to ``1 / out_stride`` of the crop. Its attributes keep the names
``stem`` / ``down`` / ``up``, so the checkpoints' state-dict keys do not depend on it.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class CropTrunk(nn.Module):
    def __init__(self, widths, out_stride: int, in_channels: int = 3):
        super().__init__()
        w = list(widths)
        self.stem = block(in_channels, w[0])
        self.down = nn.ModuleList(nn.Sequential(block(a, b, 2), block(b, b)) for a, b in zip(w, w[1:]))
        levels = len(w) - 1 - int(np.log2(out_stride))
        self.up = nn.ModuleList(block(w[-1 - i], w[-2 - i]) for i in range(levels))
        self.out_channels = w[-1 - levels]

    def features(self, x: torch.Tensor) -> torch.Tensor:
        skips = [self.stem(x)]
        for stage in self.down:
            skips.append(stage(skips[-1]))
        y = skips[-1]
        for i, step in enumerate(self.up):
            y = nn.functional.interpolate(step(y), scale_factor=2, mode="nearest") + skips[-2 - i]
        return y


def reference_depth(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(B,) the median depth of each crop's object pixels with depth (its whole crop's if none)."""
    out = np.empty(len(depth), np.float32)
    for i, (d, m) in enumerate(zip(depth, mask)):
        v = d[m & (d > 0)]
        if v.size == 0:
            v = d[d > 0]
        out[i] = np.median(v) if v.size else 1.0
    return out


def net_input(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, d_ref: np.ndarray,
              depth_scale_m: float, use_depth: bool = True) -> torch.Tensor:
    """(B, 3, S, S): gray in [-0.5, 0.5], depth relative to d_ref in depth_scale_m (0 where
    missing, clipped to +-4; all 0 without ``use_depth``), the mask."""
    g = gray.astype(np.float32) / 255.0 - 0.5
    d = np.where(depth > 0, (depth - d_ref[:, None, None]) / depth_scale_m, 0.0)
    if not use_depth:
        d = np.zeros_like(d)
    x = np.stack([g, np.clip(d, -4.0, 4.0), mask.astype(np.float32)], 1)
    return torch.from_numpy(np.ascontiguousarray(x, np.float32))


def lift(uv: np.ndarray, depth: np.ndarray, K) -> np.ndarray:
    """Camera-frame points (..., 3) of image coordinates (..., 2) at depths (...) (z-depth):
    the inverse of ``yodo.perception.cloud.project``."""
    uv, z = np.asarray(uv, np.float64), np.asarray(depth, np.float64)
    return np.stack([(uv[..., 0] - K.cx) / K.fx * z, (uv[..., 1] - K.cy) / K.fy * z, z], -1)


def count_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))


def torch_device(device: str, num_threads: int, key: str):
    """The torch device a training runs on (``key``: the config group, for the error)."""
    from yodo.errors import ConfigError

    if device == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{key}.device", "cuda requested but torch sees no CUDA device")
    if device == "cpu":
        torch.set_num_threads(num_threads)
    return torch.device(device)


def stepped_lr(n, t: int, total: int) -> float:
    """Adam's rate at step (or epoch) t of total: ``n.lr`` times ``n.lr_gamma`` for each of
    ``n.lr_milestones`` (fractions of total) passed."""
    milestones = [max(1, int(round(f * total))) for f in n.lr_milestones]
    return n.lr * n.lr_gamma ** sum(t >= m for m in milestones)


def write_training(out_dir, checkpoint: bytes, log: dict, console, seconds: float) -> None:
    """A training's two outputs, each atomically: ``model.pt`` and ``train_log.json``."""
    from pathlib import Path

    from yodo.io import atomic_write_bytes, atomic_write_json

    out = Path(out_dir)
    atomic_write_bytes(out / "model.pt", checkpoint)
    atomic_write_json(out / "train_log.json", log)
    console.print(f"wrote {out / 'model.pt'} and train_log.json ({seconds:.0f} s)")


def checkpoint_bytes(fmt: str, version: int, model: nn.Module, category: str, scan_meta: dict,
                     net_config: dict, extra: dict) -> bytes:
    """A crop net's checkpoint: its format, category, the scans' crop settings (detection crops
    the same way), the net's config and weights, and ``extra``."""
    import io

    blob = {"format": fmt, "version": version, "category": category,
            "crop_size": int(scan_meta["crop_size"]), "crop_margin": float(scan_meta["config"]["crop_margin"]),
            "crop_min_side_px": float(scan_meta["config"]["crop_min_side_px"]), "config": net_config,
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra}
    buf = io.BytesIO()
    torch.save(blob, buf)
    return buf.getvalue()


def read_checkpoint(path, fmt: str, rule: str, build):
    """(blob, net) of a checkpoint written by ``checkpoint_bytes``; ``build(blob)`` makes the net.
    Missing or corrupt -> ArtifactError naming the file and the rule that remakes it."""
    from pathlib import Path

    from yodo.errors import ArtifactError

    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing checkpoint {path} (produced by rule '{rule}')")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != fmt:
            raise ValueError(f"not a {fmt} checkpoint")
        net = build(blob)
        net.load_state_dict(blob["state_dict"])
    except Exception as e:  # unpickling / shape / key errors all mean the same thing to a user
        first = (str(e).strip().splitlines() or [""])[0]
        raise ArtifactError(f"corrupt checkpoint {path}: {type(e).__name__}: {first} (rerun rule '{rule}')") from e
    return blob, net.eval()
