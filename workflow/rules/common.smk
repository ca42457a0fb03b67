# Shared settings for the rule files.
#
# Lint "Specify a conda environment or container for each rule" is left in place on purpose: every
# rule runs `yodo`, whose software is the project's own venv (pyproject.toml pins it, `make` builds
# it). A per-rule conda env would duplicate that install; on Kubernetes the container image of the
# profile carries it.


wildcard_constraints:
    category="[a-z][a-z0-9_]*",
    layout="open|wall",
    task="gear_insertion|battery_standing|battery_assembly",
    strategy="human_naive|human_pivot|teleop_naive",
    method="[a-z][a-z0-9_]*",
    instance="[A-Za-z0-9_]+",
    tolerance="none|[0-9.]+",


# The oracle's settings (config oracle.settings) as per-setting JSON paths, and each task's category.
# layout: "wall" is the variant with a wall between the object and the receptacle (Fig. 5d).
def oracle_setting_files():
    return [f"{RESULTS}/oracle/settings/{s['task']}_{s.get('tolerance_mm', 'none')}_"
            f"{'wall' if s.get('obstacle') else 'open'}.json"
            for s in config["oracle"]["settings"]]


TASK_CATEGORY = {"gear_insertion": "gear", "battery_standing": "battery",
                 "battery_assembly": "battery"}


# The demonstrations (config demos): each one's directory, and its setting by wildcards.
def demo_files(name):
    return [f"{RESULTS}/demos/{d['task']}/{d['strategy']}/{name}" for d in config["demos"]]


def demo_setting(w):
    for d in config["demos"]:
        if d["task"] == w.task and d["strategy"] == w.strategy:
            return d
    raise ValueError(f"no demo {w.task}/{w.strategy} in config demos")


# The trials (config trials): every setting's record file, one per (method, instance). A
# setting's instances default to all test instances of its category (conf/category/<name>.yaml).
def _test_instances(category):
    import os

    import yaml

    with open(os.path.join(workflow.basedir, "conf", "category", f"{category}.yaml")) as f:
        return [e["name"] for e in yaml.safe_load(f)["test"]]


def trial_files():
    t = config["trials"]
    chosen = t.get("instances", {})
    out = []
    for s in t["settings"]:
        category = TASK_CATEGORY[s["task"]]
        tol = s.get("tolerance_mm")
        setting = f"{'none' if tol is None else float(tol)}_{'wall' if s.get('obstacle') else 'open'}"
        for method in s.get("methods", t["methods"]):
            for inst in chosen.get(category) or _test_instances(category):
                out.append(f"{RESULTS}/trials/{method}/{s['task']}/{setting}/{inst}.jsonl")
    return out


# The baselines' nets the configured methods use (kpam, kpam_bc -> kpam; kpam2, kpam2_bc -> kpam2;
# don, don_bc -> don), each with its own accuracy report per category.
def _configured_methods():
    t = config["trials"]
    return set(t["methods"]) | {m for s in t["settings"] for m in s.get("methods", [])}


def baseline_metric_files():
    variants = sorted({METHOD_MODEL[m] for m in _configured_methods() if m in METHOD_MODEL} - {"nunocs"})
    return [f"{RESULTS}/baselines/{v}/{c}/metrics.json" for v in variants for c in config["categories"]]


# DON's keypoints are given per task on its demo: the configured tasks of a category.
def don_reference_files(category):
    tasks = sorted({s["task"] for s in config["trials"]["settings"] if TASK_CATEGORY[s["task"]] == category})
    return [f"{RESULTS}/baselines/don/keypoints/{t}.json" for t in tasks]


# What each method loads: its trained model, and the parsed demo if it follows one (kPAM, kPAM 2.0
# and DON plan to an optimised goal instead); DON also the task's keypoints.
METHOD_MODEL = {"ours": "nunocs", "ours_no_tracking": "nunocs", "kpam": "kpam", "kpam_bc": "kpam",
                "kpam2": "kpam2", "kpam2_bc": "kpam2", "don": "don", "don_bc": "don"}
DEMO_FREE_METHODS = ("kpam", "kpam2", "don")


def trial_inputs(w):
    category = TASK_CATEGORY[w.task]
    model = METHOD_MODEL.get(w.method)
    if model is None:
        raise ValueError(f"unknown method {w.method!r} in config trials; known: {', '.join(METHOD_MODEL)}")
    out = dict(assets=f"{RESULTS}/assets/{category}",
               model=f"{RESULTS}/nunocs/{category}/model.pt" if model == "nunocs"
               else f"{RESULTS}/baselines/{model}/{category}/model.pt")
    if model == "don":
        out["keypoints"] = f"{RESULTS}/baselines/don/keypoints/{w.task}.json"
    if w.method not in DEMO_FREE_METHODS:
        out["demo"] = f"{RESULTS}/demos/{w.task}/{config['trials']['demo_strategy']}/parsed.npz"
    return out
