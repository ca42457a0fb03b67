"""Training of the kPAM / kPAM 2.0 keypoint net (stage ``yodo train-kpam``) on the scans of
rule ``baseline_data``.

Each step re-draws every crop box as the segmentation might (a shifted, rescaled box,
``augment_shift`` / ``augment_scale``, sampled from the stored crop by nearest neighbour), jitters
the gray and drops mask pixels; the labels are the keypoints' full-image pixels in the new box's
crop coordinates, their depths relative to the object's median depth in the new crop, and (kPAM
2.0) their axes in the camera frame. Loss: L1 on the pixel (crop pixels) and the depth (mm),
1 - cos on the axis. Adam, the rate stepped down at ``lr_milestones``.

Deterministic on the CPU for a seed. Output: ``<out_dir>/model.pt`` (atomic; the net's config,
category, variant, keypoint names and the crop's size and margin inside) and
``<out_dir>/train_log.json``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import torch

from yodo.baselines import crop_net
from yodo.baselines.crop import to_crop
from yodo.baselines.crop_net import count_parameters, reference_depth
from yodo.baselines.kpam.configuration_kpam import KpamNetConfig, TrainKpamConfig
from yodo.baselines.kpam.modeling_kpam import KeypointNet, integrate, net_input
from yodo.errors import ConfigError

CHECKPOINT_FORMAT = "yodo-kpam"
CHECKPOINT_VERSION = 1


def redraw(batch: dict, rng: np.random.Generator | None, cfg: KpamNetConfig) -> dict:
    """The batch's crops under re-drawn boxes (rng None: as stored), with their labels."""
    gray, depth, mask, box = batch["gray"], batch["depth"], batch["mask"], batch["box"]
    B, S = gray.shape[:2]
    if rng is None:
        new_box = box.copy()
        g, d, m = gray.astype(np.float32), depth, mask
    else:
        s = rng.uniform(1 - cfg.augment_scale, 1 + cfg.augment_scale, B)
        shift = rng.uniform(-cfg.augment_shift, cfg.augment_shift, (B, 2)) * box[:, 2:3]
        side = box[:, 2] * s
        centre = box[:, :2] + box[:, 2:3] / 2 + shift
        new_box = np.c_[centre - side[:, None] / 2, side]
        # New crop pixel i's centre in the old crop's coordinates, then nearest old pixel.
        i = np.arange(S) + 0.5
        old = (new_box[:, None, :2] + i[None, :, None] * (side / S)[:, None, None]
               - box[:, None, :2]) * (S / box[:, 2])[:, None, None] - 0.5
        idx = np.rint(old).astype(int)
        inside = (idx >= 0) & (idx < S)
        ix, iy = np.clip(idx[..., 0], 0, S - 1), np.clip(idx[..., 1], 0, S - 1)
        ok = inside[:, None, :, 0] & inside[:, :, None, 1]
        b = np.arange(B)[:, None, None]
        take = lambda a: np.where(ok, a[b, iy[:, :, None], ix[:, None, :]], 0)  # noqa: E731
        g, d, m = take(gray).astype(np.float32), take(depth), take(mask).astype(bool)
        g = g * rng.uniform(1 - cfg.augment_gray, 1 + cfg.augment_gray, (B, 1, 1)) \
            + rng.uniform(-cfg.augment_gray / 2, cfg.augment_gray / 2, (B, 1, 1)) * 255
        g = np.clip(g, 0, 255)
        m = m & (rng.random(m.shape) >= cfg.augment_mask_drop)
    d_ref = reference_depth(d, m)
    uv = np.stack([to_crop(batch["uv"][k], new_box[k], S) for k in range(B)])
    return dict(x=net_input(g, d, m, d_ref, cfg), box=new_box, d_ref=d_ref,
                uv=torch.from_numpy(uv.astype(np.float32)),
                depth=torch.from_numpy(((batch["kp_depth"] - d_ref[:, None]) / cfg.depth_scale_m).astype(np.float32)),
                axis=torch.from_numpy(batch["axis_camera"].astype(np.float32)))


def losses(model: KeypointNet, drawn: dict, cfg: KpamNetConfig, crop_size: int) -> dict[str, torch.Tensor]:
    res = integrate(model(drawn["x"]), crop_size)
    out = dict(uv=(res["uv"] - drawn["uv"]).abs().sum(-1).mean(),
               depth=(res["depth"] - drawn["depth"]).abs().mean() * cfg.depth_scale_m * 1e3)
    loss = cfg.lambda_uv * out["uv"] + cfg.lambda_depth * out["depth"]
    if model.oriented:
        out["axis"] = (1.0 - (res["axis"] * drawn["axis"]).sum(-1)).mean()
        loss = loss + cfg.lambda_axis * out["axis"]
    out["loss"] = loss
    return out


def lr_at(cfg: KpamNetConfig, epoch: int) -> float:
    return crop_net.stepped_lr(cfg, epoch, cfg.epochs)


def _batches(data: dict, ids: np.ndarray, size: int, rng: np.random.Generator | None):
    order = ids if rng is None else rng.permutation(ids)
    for k in range(0, len(order), size):
        sel = np.sort(order[k:k + size])
        if rng is not None and len(sel) < 2:
            continue  # BatchNorm needs two
        yield {key: data[key][sel] for key in ("gray", "depth", "mask", "box", "uv", "kp_depth", "axis_camera")}


@torch.no_grad()
def evaluate(model: KeypointNet, data: dict, ids: np.ndarray, cfg: KpamNetConfig, crop_size: int) -> dict | None:
    if len(ids) == 0:
        return None
    model.eval()
    tot, n = {}, 0
    for batch in _batches(data, ids, 64, None):
        parts = losses(model, redraw(batch, None, cfg), cfg, crop_size)
        b = len(batch["box"])
        for k, v in parts.items():
            tot[k] = tot.get(k, 0.0) + float(v) * b
        n += b
    return {k: v / n for k, v in tot.items()}


def checkpoint_bytes(model: KeypointNet, cfg: TrainKpamConfig, data_meta: dict, extra: dict) -> bytes:
    return crop_net.checkpoint_bytes(CHECKPOINT_FORMAT, CHECKPOINT_VERSION, model, cfg.category.name, data_meta,
                                     dataclasses.asdict(cfg.kpam_net),
                                     {"variant": cfg.variant, "keypoints": list(data_meta["keypoints"]), **extra})


def train(cfg: TrainKpamConfig, console=None) -> dict:
    from rich.console import Console

    from yodo.datagen.scan import load_scans, read_manifest

    n = cfg.kpam_net
    console = console or Console(stderr=True, highlight=False)
    device = crop_net.torch_device(n.device, n.num_threads, "kpam_net")
    data = load_scans(cfg.data_dir)
    meta = read_manifest(cfg.data_dir)
    if meta["category"] != cfg.category.name:
        raise ConfigError("data_dir", f"{cfg.data_dir} holds category '{meta['category']}', not "
                          f"'{cfg.category.name}'")
    total = len(data["box"])
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    # Validation on whole placements of the last instances would be cleaner; the scans are few,
    # so a random fraction of the views, fixed by the seed.
    perm = np.random.default_rng([cfg.seed, 1]).permutation(total)
    n_val = int(round(n.val_fraction * total))
    val_ids, train_ids = np.sort(perm[:n_val]), np.sort(perm[n_val:])
    if len(train_ids) < 2:
        raise ConfigError("data_dir", f"{cfg.data_dir} has {total} views; need at least 2 to train")
    S = int(meta["crop_size"])
    model = KeypointNet(n, len(meta["keypoints"]), cfg.variant == "kpam2").to(device)
    opt = torch.optim.Adam(model.parameters(), lr=n.lr, weight_decay=n.weight_decay)
    console.print(f"train-kpam {cfg.category.name} {cfg.variant}: profile={n.profile} "
                  f"params={count_parameters(model)} views={len(train_ids)}+{len(val_ids)} val "
                  f"crop={S} epochs={n.epochs}")
    log_epochs = []
    t_start = time.perf_counter()
    for epoch in range(n.epochs):
        lr = lr_at(n, epoch)
        for g in opt.param_groups:
            g["lr"] = lr
        model.train()
        tot, seen, t0 = {}, 0, time.perf_counter()
        for batch in _batches(data, train_ids, n.batch_size, rng):
            parts = losses(model, redraw(batch, rng, n), n, S)
            opt.zero_grad(set_to_none=True)
            parts["loss"].backward()
            opt.step()
            b = len(batch["box"])
            for k, v in parts.items():
                tot[k] = tot.get(k, 0.0) + float(v.detach()) * b
            seen += b
        dt = time.perf_counter() - t0
        rec = {"epoch": epoch + 1, "lr": lr, **{k: v / seen for k, v in tot.items()},
               "seconds": round(dt, 2), "views_per_s": round(seen / max(dt, 1e-9), 1)}
        if not math.isfinite(rec["loss"]):
            raise ConfigError("kpam_net.lr", f"training diverged at epoch {epoch + 1} (non-finite loss)")
        val = evaluate(model, data, val_ids, n, S)
        if val:
            rec.update({f"val_{k}": v for k, v in val.items()})
        log_epochs.append(rec)
        console.print(f"epoch {epoch + 1:>3}/{n.epochs}  loss {rec['loss']:.3f} (uv {rec['uv']:.2f} px, "
                      f"depth {rec['depth']:.2f} mm" + (f", axis {rec['axis']:.4f}" if "axis" in rec else "")
                      + ")" + (f"  val uv {val['uv']:.2f} px depth {val['depth']:.2f} mm" if val else "")
                      + f"  {rec['views_per_s']:.0f} views/s")
    seconds = time.perf_counter() - t_start
    log = {"version": 1, "category": cfg.category.name, "variant": cfg.variant, "profile": n.profile,
           "seed": cfg.seed, "data_dir": str(cfg.data_dir), "views_train": int(len(train_ids)),
           "views_val": int(len(val_ids)), "parameters": count_parameters(model),
           "seconds": round(seconds, 1), "config": dataclasses.asdict(n), "epochs": log_epochs}
    crop_net.write_training(cfg.out_dir, checkpoint_bytes(model.cpu(), cfg, meta,
                                                          {"seed": cfg.seed, "epochs_trained": n.epochs}),
                            log, console, seconds)
    return log


def run_stage(cfg: TrainKpamConfig) -> None:
    train(cfg)
