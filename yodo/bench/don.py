"""`yodo bench don`: DON's descriptor nets where their policies meet them.

For each category with a trained net (``results/baselines/don/<category>/model.pt``) and each of
its tasks' keypoints (``results/baselines/don/keypoints/<task>.json``, rule don_keypoints): the
matched keypoints' accuracy and the matching time per frame on ``views`` fresh cell scenes of the
test instances (``yodo.sim.cell_keypoints``, the policy's own segmentation), and the training
time from its log. Figures per (category, task): ``match_err_mm_median`` / ``_p90``,
``within_5mm``, ``match_err_px_median``, ``pair_axis_err_deg_median``, ``match_ms_median``.

Args: views=N (default 14), seed=N, baselines=results/baselines, assets=results/assets.
"""

from __future__ import annotations

import json
from pathlib import Path

from yodo.bench.options import parse

DEFAULTS = dict(views=14, seed=0, baselines="results/baselines", assets="results/assets")
TASKS = {"battery": ("battery_standing", "battery_assembly"), "gear": ("gear_insertion",)}


def run(args: list[str]) -> dict:
    from yodo.baselines.don.match import DonKeypoints, load_model, load_reference
    from yodo.sim.cell_keypoints import keypoint_rows, summarize

    opts, _ = parse(args, DEFAULTS, minimum=dict(views=1))
    root = Path(opts["baselines"]) / "don"
    out = {}
    for category, tasks in TASKS.items():
        path = root / category / "model.pt"
        if not path.is_file():
            out[category] = f"no model at {path} (rule train_don)"
            continue
        model = load_model(path, category=category)
        log = root / category / "train_log.json"
        if log.is_file():
            out[f"{category}_train_s"] = json.loads(log.read_text()).get("seconds")
        for task in tasks:
            ref_path = root / "keypoints" / f"{task}.json"
            if not ref_path.is_file():
                out[task] = f"no keypoints at {ref_path} (rule don_keypoints)"
                continue
            ref = load_reference(ref_path, category=category, task=task)
            tests, rows = keypoint_rows(DonKeypoints(model, ref), opts["assets"], opts["views"], opts["seed"])
            m = summarize(rows, tests, ref.names)
            out[task] = {
                "match_err_mm_median": m.get("keypoint_err_mm_median"), "match_err_mm_p90": m.get("keypoint_err_mm_p90"),
                "within_5mm": m.get("within_5mm"), "match_err_px_median": m.get("keypoint_err_px_median"),
                "pair_axis_err_deg_median": m.get("pair_axis_err_deg_median"),
                "match_ms_median": m.get("detect_ms_median"), "n_test_views": m["n_test_views"],
                "failures": m["failures"]}
            out[task] = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in out[task].items()}
    return out
