"""`yodo bench nunocs`: datagen samples/s (2 workers), training samples/s and inference ms.

Datagen includes spawning its two workers (a few seconds), so small sample counts understate
its steady rate. Training and inference are timed on the ``cpu`` profile's net (override with ``profile=paper``
etc.); inference times the whole of ``infer.predict`` (net + decode + Umeyama fit) on one thread
for clouds of the size datagen stores.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from yodo.bench.options import parse

DEFAULTS = {"profile": "cpu", "category": "gear", "datagen_samples": 200, "train_seconds": 15.0, "infer_clouds": 30}


def run(args: list[str]) -> dict:
    import numpy as np

    from yodo.assets.build import build
    from yodo.datagen.stage import generate
    from yodo.hydra_app import compose
    from yodo.nunocs.infer import as_model, benchmark
    from yodo.nunocs.model import NunocsNet
    from yodo.nunocs.train import measure_throughput
    from yodo.stages import STAGES

    a, _ = parse(args, DEFAULTS, {"datagen_samples": 2, "train_seconds": 0.1, "infer_clouds": 1})
    cat = a["category"]
    with tempfile.TemporaryDirectory(prefix="yodo-bench-nunocs-") as tmp:
        assets = Path(tmp) / "assets"
        build(compose(STAGES["assets"], [f"category={cat}", f"out_dir={assets}"]))
        data = generate(compose(STAGES["datagen"], [
            f"category={cat}", f"assets_dir={assets}", f"out_dir={Path(tmp) / 'data'}",
            f"samples={a['datagen_samples']}", f"shard_size={max(1, a['datagen_samples'] // 2)}", "workers=2"]))
        with np.load(Path(tmp) / "data" / data["shards"][0]["file"]) as z:
            clouds = list(z["points"][: a["infer_clouds"]])
    train_cfg = compose(STAGES["train-nunocs"], [f"category={cat}", f"nunocs={a['profile']}",
                                                 "data_dir=unused", "out_dir=unused"])
    n = train_cfg.nunocs
    net = NunocsNet(n).eval()
    return {
        "category": cat,
        "profile": a["profile"],
        "datagen_samples_per_s": round(a["datagen_samples"] / data["_seconds"], 2),
        "datagen_workers": 2,
        "train_samples_per_s": round(measure_throughput(n, a["train_seconds"]), 1),
        "train_points_per_cloud": n.points,
        "train_batch_size": n.batch_size,
        "infer_ms": round(benchmark(as_model(net, cat), clouds, threads=1), 2),
        "infer_points_per_cloud": int(clouds[0].shape[0]),
    }
