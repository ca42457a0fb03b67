"""The ``oracle`` and ``oracle-summary`` stages: prove each simulated task solvable.

``yodo oracle task=<name> tolerance_mm=<mm> episodes=N`` runs N seeded episodes of one setting
with the privileged oracle (``yodo.sim.oracle``) and writes one JSON of per-episode records.
Episode k uses test instance k mod (number of test instances), in manifest order, and a
placement seeded by (seed, k), so a setting's episodes are the same on every run.
``yodo oracle-summary`` gathers the settings into ``results/oracle/summary.json``:
``rows: [{task, tolerance_mm, episodes, success_rate, failure_reasons}]``.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import MISSING

from yodo.errors import ConfigError, require
from yodo.io import atomic_write_json, read_json

log = logging.getLogger("yodo.oracle")

TOLERANCE_FREE_TASKS = ("battery_standing", "battery_assembly")


@dataclass
class OracleRunConfig:
    keypose_distance_m: float = 0.05
    insert_speed_m_s: float = 0.01
    planner_budget_s: float = 3.0


@dataclass
class OracleStageConfig:
    task: str = MISSING  # gear_insertion | battery_standing | battery_assembly
    tolerance_mm: Optional[float] = None  # gear insertion: the shaft clearance
    episodes: int = 20
    seed: int = 0
    obstacle: bool = False
    assets_dir: str = "results/assets"
    out: str = MISSING
    oracle: OracleRunConfig = field(default_factory=OracleRunConfig)


@dataclass
class OracleSummaryConfig:
    inputs: list[Any] = field(default_factory=list)  # per-setting JSONs of `yodo oracle`
    out: str = MISSING


def validate_setting(task: str, tolerance_mm) -> None:
    """A task and its clearance: gear insertion needs one, the battery tasks have none."""
    from yodo.sim.tasks import TASK_IDS

    if task not in TASK_IDS:
        raise ConfigError("task", f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    if task == "gear_insertion":
        require(tolerance_mm is not None and tolerance_mm > 0, "tolerance_mm",
                "gear insertion needs the shaft clearance in mm (0.1, 0.5, 5 or 3)")
    else:
        require(tolerance_mm is None, "tolerance_mm",
                f"{task} has no clearance setting; leave it null")


def validate(cfg: OracleStageConfig) -> None:
    validate_setting(cfg.task, cfg.tolerance_mm)
    require(cfg.episodes >= 1, "episodes", f"must be >= 1, got {cfg.episodes}")
    require(cfg.oracle.planner_budget_s > 0, "oracle.planner_budget_s", "must be > 0")


def validate_summary(cfg: OracleSummaryConfig) -> None:
    require(len(cfg.inputs) > 0, "inputs", "needs at least one per-setting JSON of `yodo oracle`")


def make_env(task: str, *, assets_dir: str, obstacle: bool = False, cell=None, camera=None):
    """The task's ManiSkill env (unwrapped), with one clear error for an unknown task."""
    import gymnasium as gym

    from yodo.errors import YodoError
    from yodo.sim.tasks import TASK_IDS
    from yodo.sim.tasks.base import TaskConfig

    if task not in TASK_IDS:
        raise YodoError(f"unknown task {task!r}; known: {', '.join(TASK_IDS)}")
    task_cfg = TaskConfig(assets_dir=str(assets_dir), obstacle=obstacle)
    if cell is not None:
        task_cfg.cell = cell
    if camera is not None:
        task_cfg.camera = camera
    env = gym.make(TASK_IDS[task], task=task_cfg)
    return env.unwrapped


@contextlib.contextmanager
def frozen_heap():
    """Episodes run with every object alive at entry in the permanent generation, which the
    garbage collector skips, until exit.

    The imports (torch, ManiSkill, SAPIEN, OMPL) and an env leave some 330 thousand long-lived
    objects that every full collection scans again: 0.2 s each, about one an episode (scene
    rebuilds and planning allocate enough to trigger one). On exit they go back to the
    collector, so a closed env is still freed.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def run_setting(cfg: OracleStageConfig) -> dict:
    import numpy as np

    from yodo.sim.oracle import Oracle, OracleConfig

    env = make_env(cfg.task, assets_dir=cfg.assets_dir, obstacle=cfg.obstacle)
    tests = [e["name"] for e in env._manifest["instances"] if e["split"] == "test"]
    records = []
    t0 = time.perf_counter()
    with frozen_heap():
        for k in range(cfg.episodes):
            seed = int(np.random.SeedSequence([cfg.seed, k]).generate_state(1)[0] % 2**31)
            options = dict(instance=tests[k % len(tests)])
            if cfg.tolerance_mm is not None:
                options["clearance_mm"] = cfg.tolerance_mm
            env.reset(seed=seed, options=options)
            oracle = Oracle(env, OracleConfig(keypose_distance_m=cfg.oracle.keypose_distance_m,
                                              insert_speed_m_s=cfg.oracle.insert_speed_m_s,
                                              planner_budget_s=cfg.oracle.planner_budget_s,
                                              seed=seed))
            result = oracle.run()
            records.append(dict(episode=k, seed=seed, instance=options["instance"],
                                receptacle=env.episode.receptacle["name"],
                                clearance_mm=env.episode.receptacle.get("clearance_mm"), **result))
            log.info("%s tol=%s episode %d/%d %s: %s%s (%.1f s sim, %.1f s wall)", cfg.task,
                     cfg.tolerance_mm, k + 1, cfg.episodes, options["instance"],
                     "success" if result["success"] else "failure",
                     "" if result["success"] else f" ({result['failure_reason']})",
                     result["sim_s"], result["wall_s"])
    env.close()
    wall = time.perf_counter() - t0
    sim = sum(r["sim_s"] for r in records)
    return dict(task=cfg.task, tolerance_mm=cfg.tolerance_mm, obstacle=cfg.obstacle,
                episodes=len(records), success_rate=float(np.mean([r["success"] for r in records])),
                # as `yodo bench sim` names it: the env's build and resets and the oracle's
                # planning are in the wall time
                real_time_factor_with_planning_and_reset=sim / wall if wall > 0 else None,
                oracle=True, records=records)


def run_stage(cfg: OracleStageConfig) -> None:
    out = run_setting(cfg)
    atomic_write_json(cfg.out, out)
    log.info("%s tol=%s: success %.0f%% over %d episodes -> %s", cfg.task, cfg.tolerance_mm,
             100 * out["success_rate"], out["episodes"], cfg.out)


def summarize(cfg: OracleSummaryConfig) -> None:
    rows = []
    for path in cfg.inputs:
        s = read_json(path, produced_by="oracle")
        reasons = Counter(r["failure_reason"] for r in s["records"] if not r["success"])
        rows.append(dict(task=s["task"], tolerance_mm=s["tolerance_mm"], obstacle=s["obstacle"],
                         episodes=s["episodes"], success_rate=s["success_rate"],
                         failure_reasons=dict(sorted(reasons.items()))))
    atomic_write_json(cfg.out, dict(oracle=True, note="privileged oracle: reads simulator "
                                    "ground truth; proves the tasks solvable, not a method",
                                    rows=rows))
    for r in rows:
        log.info("%-17s tol=%-5s obstacle=%-5s %d episodes: %.0f%%", r["task"], r["tolerance_mm"],
                 r["obstacle"], r["episodes"], 100 * r["success_rate"])
