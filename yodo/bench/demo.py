"""`yodo bench demo`: the five demonstrations recorded and parsed on one core, and scored.

Figures: ``record_wall_s_per_sim_s`` (recording: wall seconds per simulated second, the camera
at 10 Hz included), ``parse_ms_per_frame`` (the whole parse over the video's frames) and
``track_frames_per_s``, each the median over the demos, and per demo the parse's accuracy
against the ground truth (``yodo.sim.demonstrator.score``).

Args: assets=DIR (default: built into a temp dir), nunocs=DIR holding <category>/model.pt
(default results/nunocs, from rule train_nunocs), seed=N, only=<task>/<strategy> (default all).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from yodo.bench.options import bench_assets, parse

DEFAULTS = dict(assets="", nunocs="results/nunocs", seed=0, only="")
DEMOS = (("gear_insertion", "human_naive"), ("gear_insertion", "human_pivot"),
         ("gear_insertion", "teleop_naive"), ("battery_standing", "human_naive"),
         ("battery_assembly", "human_naive"))


def run(args: list[str]) -> dict:
    from yodo.cores import pin_one_core

    pin_one_core(0)  # before Open3D loads (yodo.cores)
    import torch

    from yodo.demo.parse import ParseDemoConfig, parse as parse_demo
    from yodo.errors import ConfigError
    from yodo.sim.demonstrator.record import RecordDemoConfig, record
    from yodo.sim.demonstrator.score import ScoreDemoConfig, score

    opts, _ = parse(args, DEFAULTS)
    demos = [d for d in DEMOS if not opts["only"] or "/".join(d) == opts["only"]]
    if not demos:
        raise ConfigError("only", f"no demo {opts['only']!r}; known: "
                          f"{', '.join('/'.join(d) for d in DEMOS)}")
    torch.set_num_threads(1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        assets = bench_assets(opts["assets"], tmp)
        for task, strategy in demos:
            out = Path(tmp) / "demos" / task / strategy
            t0 = time.perf_counter()
            rec = record(RecordDemoConfig(task=task, strategy=strategy, seed=opts["seed"],
                                          assets_dir=str(assets), out_dir=str(out)))
            record_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            parsed = parse_demo(ParseDemoConfig(demo_dir=str(out), nunocs_dir=opts["nunocs"],
                                                assets_dir=str(assets)))
            parse_s = time.perf_counter() - t0
            m = score(ScoreDemoConfig(demo_dir=str(out), assets_dir=str(assets),
                                      out=str(out / "parse_metrics.json")))
            rows.append(dict(
                task=task, strategy=strategy, object=rec["object"], frames=rec["frames"],
                record_wall_s_per_sim_s=round(record_s / rec["sim_s"], 3),
                parse_ms_per_frame=round(parse_s * 1e3 / rec["frames"], 2),
                track_frames_per_s=round(parsed["frames_per_s"], 1),
                n_subgoals=m["n_subgoals"],
                pos_err_mm_median=round(m["pos_err_mm_median"], 3),
                pos_err_mm_max=round(m["pos_err_mm_max"], 3),
                rot_err_deg_median=round(m["rot_err_deg_median"], 3),
                rot_err_deg_max=round(m["rot_err_deg_max"], 3),
                keypose_distance_m=round(m["keypose_distance_m"], 4),
                tremor_mm_rms=round(rec["motion"]["tremor_mm_rms"], 3),
                peak_speed_m_s=round(rec["motion"]["peak_speed_m_s"], 3)))
    med = lambda k: float(np.median([r[k] for r in rows]))  # noqa: E731
    return dict(demos=len(rows), record_wall_s_per_sim_s=med("record_wall_s_per_sim_s"),
                parse_ms_per_frame=med("parse_ms_per_frame"),
                track_frames_per_s=med("track_frames_per_s"),
                pos_err_mm_max=max(r["pos_err_mm_max"] for r in rows),
                rot_err_deg_max=max(r["rot_err_deg_max"] for r in rows), rows=rows)
