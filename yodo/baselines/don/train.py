"""Training of DON's descriptor net (stage ``yodo train-don``) on the scans of rule
``baseline_data``: pairs of crops, half (``cross_instance_fraction``) of two training instances
and the rest two views of one placement, their matches and non-matches from
``correspondence``, the pixelwise contrastive loss (``loss``). Adam, the rate stepped down at
``lr_milestones`` of the steps; gray jittered per crop.

Deterministic on the CPU for a seed. Output: ``<out_dir>/model.pt`` (atomic; the net's config,
category and the crop's size and margin inside) and ``<out_dir>/train_log.json``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch

from yodo.baselines import crop_net
from yodo.baselines.crop_net import count_parameters
from yodo.baselines.don import correspondence as corr
from yodo.baselines.don.configuration_don import DonNetConfig, TrainDonConfig
from yodo.baselines.don.loss import contrastive_loss
from yodo.baselines.don.modeling_don import DescriptorNet, descriptor_input
from yodo.errors import ConfigError
from yodo.io import read_json

CHECKPOINT_FORMAT = "yodo-don"
CHECKPOINT_VERSION = 1


@dataclasses.dataclass
class PairData:
    """The scans with every crop pixel's world point and canonical coordinates."""

    data: dict
    world: np.ndarray  # (N, S*S, 3) float32
    valid: np.ndarray  # (N, S*S) bool: on the object with depth
    canon: np.ndarray  # (N, S*S, 3) float32, the instance's own frame (symmetric: radius, 0, z)
    canon_view: np.ndarray  # (N, S*S, 3) float32, azimuth from the camera's side (the same if symmetric)
    groups: dict  # (instance, placement) -> image ids
    K: object


def prepare(data: dict, meta: dict, assets_manifest: dict) -> PairData:
    from yodo.baselines.keypoints import flip_symmetric
    from yodo.perception.cloud import Intrinsics

    K = Intrinsics(**{k: meta["intrinsics"][k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    entries = {e["name"]: e for e in assets_manifest["instances"]}
    inst = [entries[n] for n in meta["instances"]]
    N, S = data["depth"].shape[:2]
    world = np.empty((N, S * S, 3), np.float32)
    canon = np.empty_like(world)
    canon_view = np.empty_like(world)
    for i in range(N):
        T = data["world_T_camera"][i]
        w = corr.to_world(T, corr.crop_points_camera(data["depth"][i], data["box"][i], K))
        e = inst[int(data["instance"][i])]
        args = (data["world_T_object"][i], np.asarray(e["bounds_m"]), flip_symmetric(e))
        symmetric = e.get("symmetry", {}).get("type") == "rotation_z"
        world[i] = w
        canon[i] = corr.canonical(w, *args, symmetric=symmetric)
        canon_view[i] = corr.canonical(w, *args, camera_world=T[:3, 3], symmetric=symmetric)
    valid = (data["mask"] & (data["depth"] > 0)).reshape(N, -1)
    groups: dict = {}
    for i, key in enumerate(zip(data["instance"].tolist(), data["placement"].tolist())):
        groups.setdefault(key, []).append(i)
    return PairData(data, world, valid, canon, canon_view, {k: np.array(v) for k, v in groups.items()}, K)


def sample_pair(p: PairData, rng: np.random.Generator, n: DonNetConfig):
    """(a, b, match_a, match_b, non_a, non_b) or None when the drawn pair shares too little."""
    d = p.data
    N = len(d["box"])
    a = int(rng.integers(N))
    instances = np.unique(d["instance"])
    cross = len(instances) > 1 and rng.random() < n.cross_instance_fraction
    if cross:
        others = np.flatnonzero(d["instance"] != d["instance"][a])
        b = int(others[rng.integers(others.size)])
        ma, mb = corr.canonical_matches(p.canon_view[a], p.valid[a], p.canon_view[b], p.valid[b],
                                        n.matches_per_pair, rng, n.cross_match_tol)
        ca, cb = p.canon_view[a], p.canon_view[b]
    else:
        group = p.groups[(int(d["instance"][a]), int(d["placement"][a]))]
        group = group[group != a]
        if group.size == 0:
            return None
        b = int(group[rng.integers(group.size)])
        ma, mb = corr.reprojection_matches(p.world[a], p.valid[a], p.world[b], p.valid[b], d["box"][b],
                                           d["world_T_camera"][b], p.K, n.matches_per_pair, rng,
                                           n.match_gap_m)
        ca, cb = p.canon[a], p.canon[b]
    if ma.size < 8:
        return None
    na, nb = corr.nonmatches(ca, ma, cb, p.valid[b], n.nonmatches_per_match, rng, n.nonmatch_min_dist)
    return a, b, ma, mb, na, nb


def jitter(gray: np.ndarray, rng: np.random.Generator, amount: float) -> np.ndarray:
    B = len(gray)
    g = gray.astype(np.float32) * rng.uniform(1 - amount, 1 + amount, (B, 1, 1)) \
        + rng.uniform(-amount / 2, amount / 2, (B, 1, 1)) * 255
    return np.clip(g, 0, 255)


def batch_loss(model: DescriptorNet, p: PairData, pairs: list, n: DonNetConfig,
               rng: np.random.Generator | None) -> dict[str, torch.Tensor]:
    d = p.data
    ids = np.array([[q[0], q[1]] for q in pairs]).ravel()
    gray = d["gray"][ids] if rng is None else jitter(d["gray"][ids], rng, n.augment_gray)
    desc = model(descriptor_input(gray, d["depth"][ids], d["mask"][ids], n))
    desc = desc.reshape(len(ids), desc.shape[1], -1)
    parts = [contrastive_loss(desc[2 * k], desc[2 * k + 1], *map(torch.from_numpy, q[2:]), n.margin)
             for k, q in enumerate(pairs)]
    return {key: torch.stack([x[key] for x in parts]).mean() for key in parts[0]}


def draw_pairs(p: PairData, rng: np.random.Generator, n: DonNetConfig, count: int) -> list:
    pairs = []
    for _ in range(50 * count):
        q = sample_pair(p, rng, n)
        if q is not None:
            pairs.append(q)
            if len(pairs) == count:
                return pairs
    raise ConfigError("data_dir", "the scans give too few correspondences to train on (fewer than 8 "
                      "matches in most pairs)")


def lr_at(n: DonNetConfig, step: int) -> float:
    return crop_net.stepped_lr(n, step, n.steps)


def checkpoint_bytes(model: DescriptorNet, cfg: TrainDonConfig, meta: dict, extra: dict) -> bytes:
    return crop_net.checkpoint_bytes(CHECKPOINT_FORMAT, CHECKPOINT_VERSION, model, cfg.category.name, meta,
                                     dataclasses.asdict(cfg.don_net), extra)


def train(cfg: TrainDonConfig, console=None) -> dict:
    from rich.console import Console

    from yodo.datagen.scan import load_scans, read_manifest

    n = cfg.don_net
    console = console or Console(stderr=True, highlight=False)
    device = crop_net.torch_device(n.device, n.num_threads, "don_net")
    meta = read_manifest(cfg.data_dir)
    if meta["category"] != cfg.category.name:
        raise ConfigError("data_dir", f"{cfg.data_dir} holds category '{meta['category']}', not "
                          f"'{cfg.category.name}'")
    assets = read_json(Path(cfg.assets_dir) / "manifest.json", produced_by="assets")
    t0 = time.perf_counter()
    pairs_data = prepare(load_scans(cfg.data_dir), meta, assets)
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    model = DescriptorNet(n).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=n.lr, weight_decay=n.weight_decay)
    console.print(f"train-don {cfg.category.name}: profile={n.profile} params={count_parameters(model)} "
                  f"D={n.descriptor_dim} input={n.input} views={len(pairs_data.valid)} steps={n.steps} "
                  f"(prepared in {time.perf_counter() - t0:.0f} s)")
    log_steps, tot, count, t_start, t_log = [], {}, 0, time.perf_counter(), time.perf_counter()
    model.train()
    for step in range(n.steps):
        lr = lr_at(n, step)
        for g in opt.param_groups:
            g["lr"] = lr
        parts = batch_loss(model, pairs_data, draw_pairs(pairs_data, rng, n, n.batch_pairs), n, rng)
        if not math.isfinite(float(parts["loss"].detach())):
            raise ConfigError("don_net.lr", f"training diverged at step {step + 1} (non-finite loss)")
        opt.zero_grad(set_to_none=True)
        parts["loss"].backward()
        opt.step()
        for k, v in parts.items():
            tot[k] = tot.get(k, 0.0) + float(v.detach())
        count += 1
        if (step + 1) % n.log_every == 0 or step + 1 == n.steps:
            dt = time.perf_counter() - t_log
            rec = {"step": step + 1, "lr": lr, **{k: v / count for k, v in tot.items()},
                   "pairs_per_s": round(count * n.batch_pairs / max(dt, 1e-9), 1)}
            log_steps.append(rec)
            console.print(f"step {step + 1:>5}/{n.steps}  loss {rec['loss']:.4f} (match {rec['match']:.4f}, "
                          f"non-match {rec['nonmatch']:.4f})  {rec['pairs_per_s']:.0f} pairs/s")
            tot, count, t_log = {}, 0, time.perf_counter()
    seconds = time.perf_counter() - t_start
    log = {"version": 1, "category": cfg.category.name, "profile": n.profile, "seed": cfg.seed,
           "data_dir": str(cfg.data_dir), "views": int(len(pairs_data.valid)),
           "parameters": count_parameters(model), "seconds": round(seconds, 1),
           "cross_instance": "canonical frame (instance-scaled; radius and height for a solid of revolution)",
           "config": dataclasses.asdict(n), "steps": log_steps}
    crop_net.write_training(cfg.out_dir, checkpoint_bytes(model.cpu().eval(), cfg, meta,
                                                          {"seed": cfg.seed, "steps_trained": n.steps}),
                            log, console, seconds)
    return log


def run_stage(cfg: TrainDonConfig) -> None:
    train(cfg)
