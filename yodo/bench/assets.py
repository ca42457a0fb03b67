"""`yodo bench assets`: time generating both categories with their receptacles."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path


def run(args: list[str]) -> dict:
    from yodo.assets.build import build
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    out: dict = {"categories": {}}
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="yodo-bench-assets-") as tmp:
        for category in ("gear", "battery"):
            cfg = compose(STAGES["assets"], [f"category={category}", f"out_dir={Path(tmp) / category}", *args])
            t0 = time.perf_counter()
            m = build(cfg)
            parts = [len(e["collision"]) for e in m["instances"]]
            out["categories"][category] = {
                "seconds": round(time.perf_counter() - t0, 3),
                "instances": len(m["instances"]),
                "receptacles": len(m["receptacles"]),
                "collision_parts_mean": round(sum(parts) / len(parts), 1),
                "collision_parts_max": max(parts),
                "triangles_max": max(e["triangles"] for e in m["instances"]),
            }
    out["total_seconds"] = round(time.perf_counter() - t_all, 3)
    return out
