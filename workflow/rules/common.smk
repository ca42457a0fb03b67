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
    study="[a-z][a-z0-9_]*",
    instance="[A-Za-z0-9_]+",
    tolerance="none|[0-9.]+",


# Cluster resources: every rule declares threads, mem_mb and runtime (minutes) so a SLURM or
# Kubernetes job asks for what it needs; locally only --cores limits (mem_mb and runtime are not
# enforced unless given to --resources). Runtimes are 3x the job's time on the 2-core machine at
# the cpu profile (docs/studies_and_report.md, "Running time"), scaled by the config where the
# work does, and at least 10 min so a slow node or start-up never kills a short job. mem_mb is at
# least twice the smoke run's max RSS (benchmark: files).
def runtime_min(seconds):
    import math

    return max(10, math.ceil(3 * seconds / 60))


# Net training by compute profile: cpu is 3x the measured job (NUNOCS 22 min, kPAM 13, DON 15);
# paper was never run here (a GPU for NUNOCS and kPAM), so it gets a bound GPU partitions allow.
TRAIN_RUNTIME = {
    "nunocs": {"smoke": 10, "cpu": 66, "paper": 720},
    "kpam": {"smoke": 10, "cpu": 40, "paper": 240},
    "don": {"smoke": 10, "cpu": 45, "paper": 720},
}
TRAIN_MEM_MB = 16000 if config["profile"] == "paper" else 4000


# GPUs per net-training job (config training_gpus; default 1 under the paper profile, whose
# NUNOCS and kPAM nets train on cuda). The executors read resource `gpu`; None leaves it unset,
# since the Kubernetes plugin treats any `gpu`, 0 included, as a GPU request.
def training_gpus():
    return config.get("training_gpus", 1 if config["profile"] == "paper" else 0) or None


# A trial job runs every instance's trials in one process: 5-8 s a trial on an idle core, ~14
# under load, plus a minute of start-up; 10 s a trial before the headroom.
def trials_runtime(wildcards):
    n = len(trial_instances(TASK_CATEGORY[wildcards.task])) * config["trials"]["trials_per_setting"]
    return runtime_min(60 + 10 * n)


# The folders a stage takes come from the job's declared input and output (params functions get
# them), never from RESULTS: under a storage provider (the Kubernetes profile) those are the job's
# local copies (.snakemake/storage/...), and RESULTS/... would name folders the job never gets.
# `parent(path, 2)` is the folder above the one holding `path`.
def parent(path, levels=1):
    import os

    for _ in range(levels):
        path = os.path.dirname(path)
    return path


# A directory output's Hydra run dir, beside it (yodo.io.beside, as conf/ has it): the output
# appears only whole, renamed into place at the end, so nothing may create it first.
def hydra_beside(path):
    from yodo.io import beside

    return beside(path, ".hydra_run")


# The commands that a study reruns with overrides of its own (rules study_train_nunocs,
# study_parse_demo), one place for both uses.
TRAIN_NUNOCS = (
    "yodo train-nunocs category={wildcards.category} nunocs={params.profile} seed={params.seed} "
    "data_dir={input.data} assets_dir={input.assets} out_dir={params.out_dir} progress=false "
    "nunocs.num_threads={threads} {params.overrides} hydra.run.dir={params.out_dir}/.hydra_run_train > {log} 2>&1")
RECORD_DEMO = (
    "yodo record-demo task={wildcards.task} strategy={wildcards.strategy} {params.settings} "
    "assets_dir={params.assets} out_dir={params.out_dir} "
    "hydra.run.dir={params.out_dir}/.hydra_run_record > {log} 2>&1")
PARSE_DEMO = (
    "yodo parse-demo demo_dir={params.demo_dir} out_dir={params.out_dir} nunocs_dir={params.nunocs} "
    "assets_dir={params.assets} {params.overrides} hydra.run.dir={params.out_dir}/.hydra_run_parse > {log} 2>&1")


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


# What record-demo is given for a demo (config demos, demo_clearance_mm, seed), with a study's
# `record` overrides in place of the keys they name (one value per key on the command line).
def record_settings(w, study_name=None):
    d = demo_setting(w)
    out = dict(instance=d.get("instance") or "null", clearance_mm=config["demo_clearance_mm"],
               seed=config["seed"])
    for o in study(study_name).get("record", []) if study_name else []:
        key, _, value = o.partition("=")
        out[key] = value
    return " ".join(f"{k}={v}" for k, v in out.items())


# The trials' instances (config trials.instances) default to all test instances of the category
# (conf/category/<name>.yaml).
def _test_instances(category):
    import os

    import yaml

    with open(os.path.join(workflow.basedir, "conf", "category", f"{category}.yaml")) as f:
        return [e["name"] for e in yaml.safe_load(f)["test"]]


# The studies (config studies): the grid of Tables I-III is "paper" (config trials); each other
# study is a grid of its own with one change: another demo, overrides of the trials, or an own
# parse of the demo videos (overrides of parse_demo) or an own NUNOCS Net (of train_nunocs).
# Upstream artifacts are the paper's wherever a study does not change them.
def study(name):
    if name == "paper":
        t = config["trials"]
        return dict(name="paper", kind="paper", methods=t["methods"], settings=t["settings"])
    for s in config.get("studies", []):
        if s["name"] == name:
            return s
    raise ValueError(f"no study {name!r} in config studies")


def study_names():
    names = ["paper"] + [s["name"] for s in config.get("studies", [])]
    if len(set(names)) != len(names):
        raise ValueError(f"config studies: names must be unique, got {', '.join(names)}")
    return names


# A study's NUNOCS folder, under `results` (RESULTS, or RESULTS as a job sees it: see parent).
def study_nunocs_dir(name, results=RESULTS):
    return f"{results}/studies/{name}/nunocs" if study(name).get("nunocs") else f"{results}/nunocs"


def study_demo(name, task):
    s = study(name)
    strategy = s.get("demo_strategy", config["trials"]["demo_strategy"])
    if not any(d["task"] == task and d["strategy"] == strategy for d in config["demos"]):
        raise ValueError(f"study {name!r} imitates the {strategy} demo of {task}, which is not in config demos")
    own = s.get("parse") or s.get("nunocs") or s.get("record")
    return f"{RESULTS}/{f'studies/{name}/' if own else ''}demos/{task}/{strategy}/parsed.npz"


def study_changes(name):
    """What a study changes, as `stage: override` strings (carried into its trial records)."""
    s = study(name)
    out = [f"demo_strategy={s['demo_strategy']}"] if "demo_strategy" in s else []
    for stage in ("record", "nunocs", "parse", "trials"):
        out += [f"{stage}:{o}" for o in s.get(stage, [])]
    return out


def hydra_list(items):
    """A Hydra list override's value, quoted for the shell: ['a=b', ...]."""
    return "'[" + ",".join(f'"{i}"' for i in items) + "]'"


def trial_instances(category):
    return config["trials"].get("instances", {}).get(category) or _test_instances(category)


# Each (study, method, setting)'s record file, with every test instance's trials.
def trial_files(names=None):
    out = []
    for name in names or study_names():
        s = study(name)
        for setting in s["settings"]:
            tol = setting.get("tolerance_mm")
            folder = f"{'none' if tol is None else float(tol)}_{'wall' if setting.get('obstacle') else 'open'}"
            for method in setting.get("methods", s["methods"]):
                out.append(f"{RESULTS}/trials/{name}/{method}/{setting['task']}/{folder}.jsonl")
    return out


# The baselines' nets the configured methods use (kpam, kpam_bc -> kpam; kpam2, kpam2_bc -> kpam2;
# don, don_bc -> don), each with its own accuracy report per category.
def _configured_methods():
    out = set()
    for name in study_names():
        s = study(name)
        out |= set(s["methods"]) | {m for setting in s["settings"] for m in setting.get("methods", [])}
    return out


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
               model=f"{study_nunocs_dir(w.study)}/{category}/model.pt" if model == "nunocs"
               else f"{RESULTS}/baselines/{model}/{category}/model.pt")
    if model == "don":
        out["keypoints"] = f"{RESULTS}/baselines/don/keypoints/{w.task}.json"
    if w.method not in DEMO_FREE_METHODS:
        out["demo"] = study_demo(w.study, w.task)
    return out


# What the run produces (rule all, and what rule runtimes waits for).
def final_products():
    return [
        *expand(f"{RESULTS}/assets/{{category}}", category=config["categories"]),
        *expand(f"{RESULTS}/nunocs/{{category}}/metrics.json", category=config["categories"]),
        f"{RESULTS}/oracle/summary.json",
        *demo_files("parse_metrics.json"),
        *demo_files("parse.png"),
        *baseline_metric_files(),
        f"{RESULTS}/tables/trials.md",
        f"{RESULTS}/paper/summary.json",
        *[f"{RESULTS}/paper/{fig}.png" for fig in ("fig5a_placements", "fig5b_strategies",
                                                   "fig5c_last_inch", "fig5d_obstacles",
                                                   "fig5e_disturbance")],
    ]


# The files of results/paper/ that the HTML report (snakemake --report) shows: one entry per
# format, captioned by workflow/report/<name>.rst.
def paper_reports(name, exts, category, **labels):
    import os

    rst = os.path.join(workflow.basedir, "workflow", "report", f"{name}.rst")
    return [report(f"{RESULTS}/paper/{name}{ext}", caption=rst, category=category,
                   labels={**labels, "format": ext[1:]}) for ext in exts]
