"""The ``datagen`` stage: shards of synthetic NUNOCS samples, made by parallel workers."""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import time
from dataclasses import asdict
from pathlib import Path

from rich.console import Console
from rich.progress import Progress

from yodo.assets.symmetry import rotation_group
from yodo.datagen.config import DatagenConfig
from yodo.datagen.shards import MANIFEST_VERSION, pack, shard_name, write_shard
from yodo.io import atomic_write_json, read_json, staged_directory

log = logging.getLogger("yodo.datagen")

_generator = None  # one per worker process


def _init_worker(cfg_dict: dict, manifest: dict) -> None:
    global _generator
    from omegaconf import OmegaConf

    from yodo.datagen.drop_scene import DropSceneGenerator

    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(DatagenConfig), cfg_dict))
    _generator = DropSceneGenerator(cfg, manifest)


def _make_shard(job: tuple[int, int, int, str]) -> dict:
    k, first, count, out_dir = job
    samples = [_generator.sample(i) for i in range(first, first + count)]
    path = Path(out_dir) / shard_name(k)
    sha = write_shard(path, pack(samples))
    return {"file": path.name, "samples": count, "first_sample": first, "sha256": sha}


def generate(cfg: DatagenConfig) -> dict:
    assets = read_json(Path(cfg.assets_dir) / "manifest.json", produced_by="assets")
    with staged_directory(cfg.out_dir) as stage:
        manifest = _generate(cfg, assets, stage)
    log.info("%s/%s: %d samples in %.1f s (%.1f samples/s) -> %s", cfg.category.name, cfg.split, cfg.samples,
             manifest["_seconds"], cfg.samples / manifest["_seconds"], Path(cfg.out_dir) / "manifest.json")
    return manifest


def _generate(cfg: DatagenConfig, assets: dict, out: Path) -> dict:
    instances = [i["name"] for i in assets["instances"] if i["split"] == cfg.split]
    jobs = [(k, first, min(cfg.shard_size, cfg.samples - first), str(out))
            for k, first in enumerate(range(0, cfg.samples, cfg.shard_size))]
    cfg_dict = asdict(cfg)
    t0 = time.perf_counter()
    shards = []
    with Progress(console=Console(stderr=True)) as progress:
        task = progress.add_task(f"datagen {cfg.category.name}/{cfg.split}", total=cfg.samples)
        if cfg.workers == 1:
            _init_worker(cfg_dict, assets)
            for job in jobs:
                shards.append(_make_shard(job))
                progress.advance(task, job[2])
        else:
            # spawn: PhysX and Open3D hold threads and state that a fork would copy half-made.
            with mp.get_context("spawn").Pool(cfg.workers, _init_worker, (cfg_dict, assets)) as pool:
                for info in pool.imap(_make_shard, jobs):
                    shards.append(info)
                    progress.advance(task, info["samples"])
    seconds = time.perf_counter() - t0
    manifest = {
        "version": MANIFEST_VERSION,
        "category": cfg.category.name,
        "split": cfg.split,
        "samples": cfg.samples,
        "points_per_sample": cfg.points_per_sample,
        "image_size": [cfg.camera.height, cfg.camera.width],
        "instances": instances,
        # The category's rotations; whether an instance is also symmetric under a flip stays in the
        # assets manifest, which training and evaluation read by instance name.
        "symmetry": rotation_group(assets, Path(cfg.assets_dir) / "manifest.json"),
        "shards": shards,
        "seed": cfg.seed,
        "config": json.loads(json.dumps(cfg_dict)),
    }
    atomic_write_json(out / "manifest.json", manifest)
    manifest["_seconds"] = seconds
    return manifest


def run_stage(cfg: DatagenConfig) -> None:
    generate(cfg)
