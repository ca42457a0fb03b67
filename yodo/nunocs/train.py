"""Training of the NUNOCS Net (stage ``yodo train-nunocs``).

The paper's recipe: Adam, lr 0.01 scaled by 0.1 at 50 % and 80 % of the epochs, batch 50, random
rotation and translation of the cloud. A rotation R about the cloud's centroid m and a translation
d map p -> R (p - m) + m + d and camera_T_nunocs -> [R T_R | R (T_t - m) + m + d]; the NUNOCS
labels live in the object frame and do not change.

Deterministic on the CPU for a seed: torch.manual_seed for the weights, one numpy Generator for the
data order, point subsets and augmentation (CUDA kernels such as gather's backward are not
bit-deterministic). Output: ``<out_dir>/model.pt`` (atomic; config, category and symmetry inside)
and ``<out_dir>/train_log.json`` (per-epoch losses, lr, samples/s).
"""

from __future__ import annotations

import dataclasses
import io
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

from yodo.assets.symmetry import load_flips
from yodo.errors import ConfigError
from yodo.geometry.similarity import random_rotations
from yodo.io import atomic_write_bytes, atomic_write_json
from yodo.nunocs.configuration_nunocs import NunocsConfig, TrainNunocsConfig
from yodo.nunocs.dataset import NunocsDataset
from yodo.nunocs.loss import nunocs_loss, symmetry_rotations
from yodo.nunocs.model import NunocsNet, count_parameters
from yodo.nunocs.polarity import train_polarity

CHECKPOINT_FORMAT = "yodo-nunocs"
CHECKPOINT_VERSION = 1


def lr_at(cfg: NunocsConfig, epoch: int) -> float:
    """Learning rate of 0-based ``epoch``: lr * gamma^(number of milestones reached)."""
    milestones = [max(1, int(round(f * cfg.epochs))) for f in cfg.lr_milestones]
    return cfg.lr * cfg.lr_gamma ** sum(epoch >= m for m in milestones)


def augment(points: np.ndarray, camera_T_nunocs: np.ndarray, rng: np.random.Generator,
            rotation_deg: float, translation_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotate each cloud about its centroid and translate it; move its pose the same way."""
    b = points.shape[0]
    rot = random_rotations(rng, b, rotation_deg) if rotation_deg > 0 else np.repeat(np.eye(3)[None], b, 0)
    d = rng.uniform(-translation_m, translation_m, size=(b, 3)) if translation_m > 0 else np.zeros((b, 3))
    m = points.mean(axis=1, dtype=np.float64)  # (b, 3)
    pts = np.einsum("bij,bnj->bni", rot, points - m[:, None]) + (m + d)[:, None]
    T = np.array(camera_T_nunocs, dtype=np.float64, copy=True)
    T[:, :3, :3] = rot @ T[:, :3, :3]
    T[:, :3, 3] = np.einsum("bij,bj->bi", rot, T[:, :3, 3] - m) + m + d
    return pts.astype(np.float32), T.astype(np.float32)


def _to(x: np.ndarray, device) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)).to(device)


def batch_flips(batch: dict, flip_of_instance: torch.Tensor | None, device) -> torch.Tensor | None:
    """(B,) bool: whether each sample's instance is flip-symmetric; None when no instance is."""
    if flip_of_instance is None:
        return None
    return flip_of_instance[torch.from_numpy(np.asarray(batch["instance"], dtype=np.int64))].to(device)


def train_step(model: NunocsNet, opt: torch.optim.Optimizer, batch: dict, rots: torch.Tensor,
               cfg: NunocsConfig, rng: np.random.Generator, device,
               flip_of_instance: torch.Tensor | None = None) -> dict[str, float]:
    pts, _ = augment(batch["points"], batch["camera_T_nunocs"], rng, cfg.augment_rotation_deg,
                     cfg.augment_translation_m)
    out = model(_to(pts, device))
    parts = nunocs_loss(out, _to(batch["nunocs"], device), _to(batch["scale"], device), rots, cfg,
                        batch_flips(batch, flip_of_instance, device))
    opt.zero_grad(set_to_none=True)
    parts["loss"].backward()
    opt.step()
    return {k: float(parts[k].detach()) for k in ("loss", "nunocs", "scale")}


@torch.no_grad()
def recalibrate_batchnorm(model: NunocsNet, batches, cfg: NunocsConfig, rng: np.random.Generator, device) -> int:
    """Reset every BatchNorm's running stats and recompute them as the plain average over
    ``batches`` (augmented like training), weights untouched. Returns the batches used."""
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    if not bns:
        return 0
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average
    model.train()
    used = 0
    try:
        for batch in batches:
            pts, _ = augment(batch["points"], batch["camera_T_nunocs"], rng, cfg.augment_rotation_deg,
                             cfg.augment_translation_m)
            model(_to(pts, device))
            used += 1
    finally:
        for m, mom in zip(bns, momenta):
            m.momentum = mom
        model.eval()
    return used


def make_optimizer(model: NunocsNet, cfg: NunocsConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def _device(cfg: NunocsConfig) -> torch.device:
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("nunocs.device", "cuda requested but torch sees no CUDA device")
    return torch.device(cfg.device)


def seed_everything(seed: int) -> np.random.Generator:
    torch.manual_seed(seed)
    return np.random.default_rng(seed)


@torch.no_grad()
def evaluate(model: NunocsNet, ds: NunocsDataset, ids: np.ndarray, rots: torch.Tensor, cfg: NunocsConfig,
             device, flip_of_instance: torch.Tensor | None = None) -> dict[str, float] | None:
    if len(ids) == 0:
        return None
    model.eval()
    tot = {"loss": 0.0, "nunocs": 0.0, "scale": 0.0}
    n = 0
    for batch in ds.iter_batches(ids, cfg.batch_size, None, cfg.points, window=cfg.shuffle_window):
        out = model(_to(batch["points"], device))
        parts = nunocs_loss(out, _to(batch["nunocs"], device), _to(batch["scale"], device), rots, cfg,
                            batch_flips(batch, flip_of_instance, device))
        b = len(batch["ids"])
        for k in tot:
            tot[k] += float(parts[k]) * b
        n += b
    return {k: v / n for k, v in tot.items()}


def checkpoint_bytes(model: NunocsNet, cfg: NunocsConfig, category: str, symmetry: dict, extra: dict) -> bytes:
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    blob = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "category": category,
            "symmetry": dict(symmetry), "config": dataclasses.asdict(cfg), "state_dict": state, **extra}
    buf = io.BytesIO()
    torch.save(blob, buf)
    return buf.getvalue()


def _console(enabled: bool = True):
    from rich.console import Console

    return Console(stderr=True, quiet=not enabled, highlight=False)


def train(cfg: TrainNunocsConfig, *, console=None) -> dict:
    """Train on ``cfg.data_dir``, write model.pt + train_log.json to ``cfg.out_dir``; return the log."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    n = cfg.nunocs
    device = _device(n)
    if device.type == "cpu":
        torch.set_num_threads(n.num_threads)
    console = console or _console()
    ds = NunocsDataset(cfg.data_dir, n.num_samples, cache_shards=max(n.shuffle_window, 1))
    if ds.category is not None and ds.category != cfg.category.name:
        raise ConfigError("data_dir", f"{cfg.data_dir} holds category '{ds.category}', not '{cfg.category.name}'")
    if n.num_samples > ds.available:
        console.print(f"[yellow]warning:[/] nunocs.num_samples={n.num_samples} but {cfg.data_dir} has only "
                      f"{ds.available} samples; training on all of them")
    train_ids, val_ids = ds.split(n.val_fraction)
    min_batch = 2 if n.norm == "batch" else 1
    if len(train_ids) < min_batch:
        raise ConfigError("nunocs.num_samples", f"need at least {min_batch} training samples, have {len(train_ids)}")
    rng = seed_everything(cfg.seed)
    model = NunocsNet(n).to(device)
    opt = make_optimizer(model, n)
    rots = symmetry_rotations(ds.symmetry, n.symmetric_loss).to(device)
    flips = load_flips(cfg.assets_dir, ds.instances)
    flip_of_instance = torch.from_numpy(flips)
    console.print(f"train-nunocs {cfg.category.name}: profile={n.profile} head={n.head} "
                  f"params={count_parameters(model)} samples={len(train_ids)}+{len(val_ids)} val "
                  f"points={n.points} epochs={n.epochs} |Q|={rots.shape[0]} "
                  f"(x2 for {int(flips.sum())} of {len(flips)} flip-symmetric instances) device={device}")
    epochs_log = []
    steps_per_epoch = math.ceil(len(train_ids) / n.batch_size)
    t_start = time.perf_counter()
    with Progress(TextColumn("epoch {task.fields[epoch]}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("loss {task.fields[loss]:.4g}"), TimeRemainingColumn(), console=console,
                  transient=True, disable=not (cfg.progress and console.is_terminal)) as progress:
        task = progress.add_task("train", total=steps_per_epoch, epoch=0, loss=float("nan"))
        for epoch in range(n.epochs):
            lr = lr_at(n, epoch)
            for g in opt.param_groups:
                g["lr"] = lr
            model.train()
            progress.reset(task, total=steps_per_epoch, epoch=epoch + 1, loss=float("nan"))
            tot = {"loss": 0.0, "nunocs": 0.0, "scale": 0.0}
            seen = 0
            t0 = time.perf_counter()
            for batch in ds.iter_batches(train_ids, n.batch_size, rng, n.points, window=n.shuffle_window,
                                         min_batch=min_batch):
                parts = train_step(model, opt, batch, rots, n, rng, device, flip_of_instance)
                b = len(batch["ids"])
                for k in tot:
                    tot[k] += parts[k] * b
                seen += b
                progress.update(task, advance=1, loss=parts["loss"])
            dt = time.perf_counter() - t0
            if not all(math.isfinite(v) for v in tot.values()):
                raise ConfigError("nunocs.lr", f"training diverged at epoch {epoch + 1} (non-finite loss)")
            rec = {"epoch": epoch + 1, "lr": lr, **{k: v / max(seen, 1) for k, v in tot.items()},
                   "samples": seen, "seconds": round(dt, 3), "samples_per_s": round(seen / max(dt, 1e-9), 2)}
            val = evaluate(model, ds, val_ids, rots, n, device, flip_of_instance)
            if val:
                rec.update({f"val_{k}": v for k, v in val.items()})
            epochs_log.append(rec)
            console.print(f"epoch {epoch + 1:>3}/{n.epochs}  loss {rec['loss']:.4f}  (nunocs {rec['nunocs']:.4f}, "
                          f"scale {rec['scale']:.4f})" + (f"  val {rec['val_loss']:.4f}" if val else "")
                          + f"  lr {lr:.2g}  {rec['samples_per_s']:.1f} samples/s")
    if n.bn_recalibration_batches > 0:
        batches = itertools.islice(ds.iter_batches(train_ids, n.batch_size, rng, n.points, window=n.shuffle_window,
                                                   min_batch=min_batch), n.bn_recalibration_batches)
        used = recalibrate_batchnorm(model, batches, n, rng, device)
        val = evaluate(model, ds, val_ids, rots, n, device, flip_of_instance)
        if used and val:
            epochs_log[-1].update({f"val_{k}_recalibrated": v for k, v in val.items()})
            console.print(f"BatchNorm stats recalibrated on {used} batches: val {val['loss']:.4f}")
    polarity, polarity_log = train_polarity(ds, train_ids, val_ids, ~flips, n, rng, device, console)
    total_s = time.perf_counter() - t_start
    out_dir = Path(cfg.out_dir)
    log = {"version": 1, "category": cfg.category.name, "profile": n.profile, "seed": cfg.seed,
           "data_dir": str(cfg.data_dir), "samples_available": ds.available, "samples_train": int(len(train_ids)),
           "samples_val": int(len(val_ids)), "parameters": count_parameters(model), "device": str(device),
           "seconds": round(total_s, 2), "config": dataclasses.asdict(n), "symmetry": ds.symmetry,
           "flip_symmetric_instances": [name for name, f in zip(ds.instances, flips) if f], "epochs": epochs_log,
           "polarity": polarity_log}
    extra = {"seed": cfg.seed, "epochs_trained": n.epochs,
             "final_loss": epochs_log[-1]["loss"] if epochs_log else None,
             "polarity_state_dict": None if polarity is None else
             {k: v.detach().cpu() for k, v in polarity.state_dict().items()}}
    atomic_write_bytes(out_dir / "model.pt", checkpoint_bytes(model.cpu(), n, cfg.category.name, ds.symmetry, extra))
    atomic_write_json(out_dir / "train_log.json", log)
    console.print(f"wrote {out_dir / 'model.pt'} and train_log.json ({total_s:.1f} s)")
    return log


def run_stage(cfg: TrainNunocsConfig) -> None:
    train(cfg, console=_console(True))


def measure_throughput(cfg: NunocsConfig | TrainNunocsConfig, seconds: float = 10.0, *,
                       threads: int | None = None, seed: int = 0) -> float:
    """Training samples/s of ``cfg``'s net (batch_size x points, its loss and augmentation) on
    random clouds: one warm-up step, then full steps until ``seconds`` have passed (>= 2 steps)."""
    n = cfg.nunocs if isinstance(cfg, TrainNunocsConfig) else cfg
    device = _device(n)
    old = torch.get_num_threads()
    if device.type == "cpu":
        torch.set_num_threads(threads or n.num_threads)
    try:
        rng = seed_everything(seed)
        model = NunocsNet(n).to(device)
        model.train()
        opt = make_optimizer(model, n)
        rots = symmetry_rotations({"type": "rotation_z", "axis": [0, 0, 1], "step_deg": 5.0, "order": 72},
                                  n.symmetric_loss).to(device)
        flip_of_instance = torch.ones(1, dtype=torch.bool)  # the costlier case: every cloud flip-symmetric
        b, p = max(n.batch_size, 2), n.points
        batch = {"points": (rng.normal(size=(b, p, 3)) * 0.03 + [0, 0, 0.6]).astype(np.float32),
                 "nunocs": rng.uniform(size=(b, p, 3)).astype(np.float32),
                 "scale": np.c_[np.ones(b), rng.uniform(0.2, 2, size=(b, 2))].astype(np.float32),
                 "camera_T_nunocs": np.repeat(np.eye(4, dtype=np.float32)[None], b, 0),
                 "instance": np.zeros(b, dtype=np.int32)}
        train_step(model, opt, batch, rots, n, rng, device, flip_of_instance)
        steps, t0 = 0, time.perf_counter()
        while steps < 2 or time.perf_counter() - t0 < seconds:
            train_step(model, opt, batch, rots, n, rng, device, flip_of_instance)
            steps += 1
        if device.type == "cuda":
            torch.cuda.synchronize()
        return steps * b / (time.perf_counter() - t0)
    finally:
        torch.set_num_threads(old)


if __name__ == "__main__":  # pragma: no cover - `yodo train-nunocs` is the entry point
    sys.exit("use: yodo train-nunocs category=<gear|battery> nunocs=<smoke|cpu|paper>")
