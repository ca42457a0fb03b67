"""`yodo bench trials`: trials of a method in the cell on one core, perception included.

Figures: ``trial_wall_s_median`` and ``trial_wall_s_p90`` over the trials, the median wall and
simulated seconds of each phase (perception, grasp, planning, catbc), the median last-inch time
and the success rate. Trials: ``per_task`` on each task (gear insertion at 0.5 mm), on the test
instances in turn, placements as the trials stage seeds them.

Args: results=DIR (default results: the pipeline's assets, NUNOCS models, keypoint nets and
parsed demos; or each apart: assets=DIR, nunocs=DIR, baselines=DIR holding
<variant>/<category>/model.pt, demos=DIR holding <task>/<strategy>/parsed.npz),
method=ours|ours_no_tracking|kpam|kpam_bc|kpam2|kpam2_bc|don|don_bc, per_task=N (default 3), seed=N,
demo_strategy=human_naive, tasks=a,b (default all three).
"""

from __future__ import annotations

import numpy as np

from yodo.bench.options import parse

DEFAULTS = dict(results="results", assets="", nunocs="", baselines="", demos="", method="ours", per_task=3,
                seed=0, demo_strategy="human_naive",
                tasks="gear_insertion,battery_standing,battery_assembly")
SETTINGS = (("gear_insertion", 0.5, "gear"), ("battery_standing", None, "battery"),
            ("battery_assembly", None, "battery"))  # task, clearance, category
PHASES = ("perception", "grasp", "planning", "catbc")


def run(args: list[str]) -> dict:
    from yodo.cores import pin_one_core

    pin_one_core(0)  # before Open3D loads (yodo.cores)
    import torch

    from yodo.errors import ConfigError
    from yodo.sim.tasks.base import load_manifest
    from yodo.trials.methods import method
    from yodo.trials.runner import Setting, TrialsConfig

    opts, _ = parse(args, DEFAULTS, minimum=dict(per_task=1))
    method(opts["method"])
    torch.set_num_threads(1)
    root = opts["results"]
    assets = opts["assets"] or f"{root}/assets"
    nunocs = opts["nunocs"] or f"{root}/nunocs"
    baselines = opts["baselines"] or f"{root}/baselines"
    demos = opts["demos"] or f"{root}/demos"
    tasks = [t for t in opts["tasks"].split(",") if t]
    unknown = sorted(set(tasks) - {t for t, _, _ in SETTINGS})
    if unknown or not tasks:
        raise ConfigError("tasks", f"unknown tasks {unknown}; known: "
                          f"{', '.join(t for t, _, _ in SETTINGS)}")
    records = []
    for task, tol, category in [s for s in SETTINGS if s[0] in tasks]:
        _, manifest = load_manifest(assets, category)
        tests = sorted(e["name"] for e in manifest["instances"] if e["split"] == "test")
        setting = Setting(TrialsConfig(method=opts["method"], task=task, tolerance_mm=tol, instances=tests,
                                       demo=f"{demos}/{task}/{opts['demo_strategy']}/parsed.npz",
                                       assets_dir=assets, nunocs_dir=nunocs, baselines_dir=baselines, out="",
                                       seed=opts["seed"]))
        try:
            for k in range(opts["per_task"]):
                setting.select(tests[k % len(tests)])
                records.append(setting.trial(k // len(tests)))
        finally:
            setting.env.close()
    wall = np.array([r["wall_s"] for r in records])
    timed = [r["phases"] for r in records if "phases" in r]  # a trial that raised early has none
    phases = {p: {f"{kind}_median": float(np.median([t[p][kind] for t in timed])) if timed else None
                  for kind in ("wall_s", "sim_s")} for p in PHASES}
    inch = [r["last_inch_s"] for r in records if r.get("last_inch_s") is not None]
    return dict(method=opts["method"], trials=len(records),
                trial_wall_s_median=float(np.median(wall)),
                trial_wall_s_p90=float(np.percentile(wall, 90)),
                trial_sim_s_median=float(np.median([r["sim_s"] for r in records])),
                phases=phases, last_inch_s_median=float(np.median(inch)) if inch else None,
                success_rate=float(np.mean([r["success"] for r in records])),
                per_task={t: [dict(instance=r["instance"], success=r["success"],
                                   failure_reason=r["failure_reason"], wall_s=round(r["wall_s"], 2))
                              for r in records if r["task"] == t] for t in tasks},
                cores=1)
