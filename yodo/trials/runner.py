"""The ``trials`` stage: ``yodo trials method=<m> task=<t> [tolerance_mm=] instance=<i> trials=5``
runs one setting's trials of one method on one test instance (or, ``instances=[...]``, on
several in one job: the pipeline's ``results/trials/<study>/<method>/<task>/<tolerance or
none>_<layout>.jsonl``) and writes one JSON line per trial to ``out``, atomically once all have run.

Placements are seeded by (seed, task, tolerance, layout, instance, trial index) and nothing of
the method, so every method meets the same scenes. The policy runs inside the env's
ground-truth guard (``YodoTaskEnv.policy_step``); the settling, the verdict and the scoring of
its estimates against the truth (start pose, polarity, tracker) run outside it. A trial that
raises is a recorded failure (``error``) with the exception's message; the job goes on
(``fault.one_in`` injects such faults, seeded, to prove it).
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from omegaconf import MISSING

from yodo.sim.camera import CameraConfig
from yodo.trials.disturbance import DisturbanceConfig, Push
from yodo.trials.disturbance import validate as validate_disturbance
from yodo.trials.faults import Fault, FaultConfig
from yodo.trials.faults import validate as validate_faults

from yodo.errors import ArtifactError, ConfigError, YodoError, require
from yodo.policy.yodo_policy import YodoPolicyConfig
from yodo.policy.yodo_policy import validate as validate_policy
from yodo.io import atomic_write_text
from yodo.sim.cell_start import box_errors, true_box

log = logging.getLogger("yodo.trials")
LAYOUTS = ("open", "wall")


@dataclass
class TrialsConfig:
    method: str = MISSING  # ours | ours_no_tracking | kpam | kpam_bc | kpam2 | kpam2_bc
    task: str = MISSING
    tolerance_mm: Optional[float] = None
    instance: Optional[str] = None  # a test instance of the task's category
    # Or several, run one after the other in one job (the pipeline's: a setting's test instances),
    # so that they share one start-up, env and model load.
    instances: list[str] = field(default_factory=list)
    trials: int = 5
    seed: int = 0
    obstacle: bool = False  # the layout with the wall (paper Fig. 5d)
    assets_dir: str = "results/assets"
    nunocs_dir: str = "results/nunocs"
    # <variant>/<category>/model.pt of rules train_kpam, train_don; don/keypoints/<task>.json
    baselines_dir: str = "results/baselines"
    demo: Optional[str] = None  # the parsed demo (parsed.npz of rule parse_demo), if the method follows one
    out: str = MISSING
    record_video: bool = False  # a GIF per trial beside out: gray view, tracked box, sub-goal
    camera: CameraConfig = field(default_factory=CameraConfig)  # the cell camera's sensor model
    # Fig. 5(e): a seeded push displaces the object in the hand during CatBC (trials.disturbance).
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    # Seeded faults: about one trial in fault.one_in raises inside the simulation (yodo.trials.faults).
    fault: FaultConfig = field(default_factory=FaultConfig)
    # The study these trials belong to (config studies: Fig. 5b, the ablations): "paper" is the
    # grid of Tables I-III; kind and changes (its overrides) are carried into every record.
    study: str = "paper"
    study_kind: str = "paper"
    study_changes: list[str] = field(default_factory=list)
    # The policy's settings, every method's (``policy.hold_slip_deg=null``; a study's ``trials``
    # overrides can set them). The method sets whether it tracks, and the trial its seed.
    policy: YodoPolicyConfig = field(default_factory=YodoPolicyConfig)


STUDY_KINDS = ("paper", "strategy", "ablation", "disturbance", "fault")


def validate(cfg: TrialsConfig) -> None:
    from yodo.sim.camera import validate as validate_camera
    from yodo.sim.oracle_stage import validate_setting
    from yodo.trials.methods import method

    m = method(cfg.method)
    validate_camera(cfg.camera, "camera")
    validate_disturbance(cfg.disturbance)
    validate_faults(cfg.fault)
    require(cfg.study_kind in STUDY_KINDS, "study_kind",
            f"must be one of {', '.join(STUDY_KINDS)}, got {cfg.study_kind!r}")
    validate_setting(cfg.task, cfg.tolerance_mm)
    validate_policy(cfg.policy)
    require(not m.demo or bool(cfg.demo), "demo", f"{cfg.method} follows a parsed demo: set demo=<parsed.npz>")
    require(cfg.trials >= 1, "trials", f"must be >= 1, got {cfg.trials}")
    require(bool(cfg.instance) != bool(cfg.instances), "instances",
            "give one test instance (instance=<name>) or a list (instances=[<name>,...]), not both")
    require(len(set(instance_list(cfg))) == len(instance_list(cfg)), "instances", "must not repeat an instance")


def policy_changes(settings: YodoPolicyConfig) -> dict:
    """The policy's settings that differ from the defaults, by dotted key (each record's)."""
    from omegaconf import OmegaConf

    def leaves(node, prefix=""):
        for k, v in node.items():
            if isinstance(v, dict):
                yield from leaves(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    now = dict(leaves(OmegaConf.to_container(OmegaConf.structured(settings))))
    default = dict(leaves(OmegaConf.to_container(OmegaConf.structured(YodoPolicyConfig()))))
    return {k: v for k, v in now.items() if v != default[k]}


def instance_list(cfg: TrialsConfig) -> list[str]:
    return [cfg.instance] if cfg.instance else [str(i) for i in cfg.instances]


def layout(obstacle: bool) -> str:
    return LAYOUTS[int(bool(obstacle))]


def setting_name(tolerance_mm, obstacle: bool) -> str:
    """The folder of a setting's records: ``<tolerance or none>_<layout>``."""
    tol = "none" if tolerance_mm is None else str(float(tolerance_mm))
    return f"{tol}_{layout(obstacle)}"


def placement_seed(seed: int, task: str, tolerance_mm, obstacle: bool, instance: str,
                   k: int) -> int:
    """The env's reset seed of trial k of a setting: the same for every method."""
    key = zlib.crc32(f"{task}|{setting_name(tolerance_mm, obstacle)}|{instance}".encode())
    return int(np.random.SeedSequence([seed, key, k]).generate_state(1)[0] % 2**31)


class _Truth:
    """A control listener of the harness: the object's true pose at each control step, to
    score the tracker's estimates against."""

    def __init__(self, env):
        self.env, self.t, self.box = env, [], []

    def __call__(self) -> None:
        self.t.append(self.env.elapsed_s)
        self.box.append(true_box(self.env))

    def at(self, t: float) -> np.ndarray:
        i = int(np.clip(np.searchsorted(self.t, t - 1e-9), 0, len(self.t) - 1))
        return self.box[i]


def _tracker_errors(env, policy, truth: _Truth) -> dict:
    """The tracker's estimates against the truth: over every frame, and at the last frame
    before the keypose and before the release (where the in-hand pose decides the insertion)."""
    tracked = getattr(policy, "tracked", None)
    if not tracked or not truth.t:
        return {}
    errs = [box_errors(env, T, truth.at(t)) for t, T in tracked]
    out = dict(tracker_frames=len(errs),
               tracker_err_mm_median=float(np.median([e["trans_err_mm"] for e in errs])))
    times = np.array([t for t, _ in tracked])
    for mark, t in getattr(policy, "marks", {}).items():
        i = int(np.searchsorted(times, t + 1e-9)) - 1
        if i >= 0:
            out[f"tracker_err_mm_{mark}"] = errs[i]["trans_err_mm"]
            out[f"tracker_lateral_err_mm_{mark}"] = errs[i]["lateral_err_mm"]
            out[f"tracker_err_deg_{mark}"] = errs[i]["rot_err_deg"]
    return out


def _belief_errors(env, policy, truth: _Truth) -> dict:
    """The object's pose the policy acted on (the hand's kinematics and its estimate of the
    hold) against the truth, at the keypose and at the release."""
    out = {}
    for mark, T in getattr(policy, "beliefs", {}).items():
        e = box_errors(env, T, truth.at(policy.marks[mark.removesuffix("_carried")]))
        out[f"inhand_err_mm_{mark}"] = e["trans_err_mm"]
        out[f"inhand_lateral_err_mm_{mark}"] = e["lateral_err_mm"]
        out[f"inhand_err_deg_{mark}"] = e["rot_err_deg"]
    return out


def placement(rec_T_box: np.ndarray) -> dict:
    """Where an object starts relative to the receptacle (Fig. 5a): its box centre in the
    receptacle frame and, for an object lying down, the heading of its axis (category z)."""
    x, y = (float(v) for v in rec_T_box[:2, 3])
    z = rec_T_box[:3, 2]
    lying = float(np.hypot(z[0], z[1])) > 0.7
    return dict(x_m=x, y_m=y, axis_deg=float(np.degrees(np.arctan2(z[1], z[0]))) if lying else None)


def _start_errors(env, policy, truth: _Truth) -> dict:
    look = getattr(policy, "look", None)
    if look is None or not truth.box:
        return {}
    e = box_errors(env, look.start.world_T_box, truth.box[0])
    out = dict(start_rot_err_deg=e["rot_err_deg"], start_trans_err_mm=e["trans_err_mm"],
               start_lateral_err_mm=e["lateral_err_mm"])
    if not e["flip_symmetric"]:
        out["start_polarity_ok"] = not e["turned_over"]
    det = getattr(look.start, "detection", None)
    if det is not None:  # a keypoint method's own accuracy at the start
        from yodo.baselines.keypoints import ordered

        box = np.eye(4)
        box[:3, 3] = np.mean(env.episode.instance["bounds_m"], axis=0)
        true_pts, _ = ordered(env.episode.instance, truth.box[0] @ np.linalg.inv(box))
        out["start_keypoint_err_mm"] = (np.linalg.norm(det.points_world - true_pts, axis=1) * 1e3).tolist()
    return out


class Setting:
    """One (method, task, tolerance, layout) on its test instances: the env and the method's
    models, loaded once; ``select`` picks the instance the next trials place."""

    def __init__(self, cfg: TrialsConfig):
        from yodo.nunocs.infer import load_model
        from yodo.policy.reprojection import DemoTrajectory
        from yodo.sim.oracle_stage import TOLERANCE_FREE_TASKS, make_env
        from yodo.trials.methods import method

        self.cfg = cfg
        self.method = method(cfg.method)
        self.factory = self.method.make
        self.policy_changes = policy_changes(cfg.policy)
        self.demo = DemoTrajectory.load(cfg.demo, task=cfg.task) if self.method.demo else None
        self.env = make_env(cfg.task, assets_dir=cfg.assets_dir, obstacle=cfg.obstacle,
                            camera=cfg.camera)
        category = self.env.category
        self.nunocs = self.keypoints = None
        try:
            if self.method.model == "nunocs":
                self.nunocs = load_model(Path(cfg.nunocs_dir) / category / "model.pt")
                if self.nunocs.category != category:
                    raise YodoError(f"the NUNOCS model {self.nunocs.path} is of category "
                                    f"{self.nunocs.category!r}, not {category!r} ({cfg.task})")
            elif self.method.model == "don":
                from yodo.baselines.don.match import DonKeypoints, load_model as load_descriptors
                from yodo.baselines.don.match import load_reference

                model = load_descriptors(Path(cfg.baselines_dir) / "don" / category / "model.pt",
                                         category=category)
                self.keypoints = DonKeypoints(model, load_reference(
                    Path(cfg.baselines_dir) / "don" / "keypoints" / f"{cfg.task}.json", category=category,
                    task=cfg.task, descriptor_dim=model.cfg.descriptor_dim))
            else:
                from yodo.baselines.kpam.detect import load_model as load_keypoints

                self.keypoints = load_keypoints(
                    Path(cfg.baselines_dir) / self.method.model / category / "model.pt",
                    category=category, variant=self.method.model)
        except YodoError:
            self.env.close()
            raise
        tests = sorted(n for n, e in self.env._instances.items() if e["split"] == "test")
        for name in instance_list(cfg):
            if name not in tests:
                self.env.close()
                raise ConfigError("instance", f"{name!r} is not a test instance of "
                                  f"{category}; test instances: {', '.join(tests)}")
        self.options = {}
        if cfg.task not in TOLERANCE_FREE_TASKS:
            self.options["clearance_mm"] = cfg.tolerance_mm
        self.select(instance_list(cfg)[0])
        self._meshes = {}

    def select(self, instance: str) -> None:
        self.instance = self.options["instance"] = instance

    def models(self):
        import trimesh

        from yodo.policy.yodo_policy import Models

        rec = self.env.episode.receptacle  # its CAD model, kind and parameters: not its pose
        if rec["name"] not in self._meshes:
            paths = [self.env._root / rec["mesh"]] + [self.env._root / p for p in rec["collision"]]
            for path in paths:
                if not path.is_file():
                    raise ArtifactError(f"missing receptacle mesh {path} (produced by rule 'assets')")
            self._meshes[rec["name"]] = [trimesh.load(p, force="mesh") for p in paths]
        mesh, *parts = self._meshes[rec["name"]]
        demo_params = None
        if self.demo is not None:
            demo_rec = {r["name"]: r for r in self.env._manifest["receptacles"]}.get(
                self.demo.meta["receptacle"])
            if demo_rec is None:
                raise ArtifactError(f"the demo's receptacle {self.demo.meta['receptacle']!r} is not "
                                    f"in the {self.env.category} manifest (rule 'assets')")
            demo_params = demo_rec["params"]
        return Models(self.nunocs, self.demo, mesh, rec["kind"], rec["params"], parts,
                      demo_receptacle_params=demo_params, keypoints=self.keypoints)

    def trial(self, k: int) -> dict:
        from yodo.planning.motion import MotionFailure
        from yodo.policy.yodo_policy import Cell
        from yodo.sim.recording import CameraSampler

        cfg, env = self.cfg, self.env
        seed = placement_seed(cfg.seed, cfg.task, cfg.tolerance_mm, cfg.obstacle, self.instance, k)
        record = dict(study=cfg.study, study_kind=cfg.study_kind, study_changes=list(cfg.study_changes),
                      policy_changes=self.policy_changes, method=cfg.method, task=cfg.task, tolerance_mm=cfg.tolerance_mm,
                      layout=layout(cfg.obstacle), instance=self.instance, trial=k, seed=seed)
        t0 = time.perf_counter()
        try:
            env.reset(seed=seed, options=self.options)
        except YodoError:  # the setting itself is wrong (a clearance without shafts): the job's error
            raise
        except Exception as e:  # PhysX refused the scene: the trial is lost, not the job
            return dict(record, success=False, failure_reason="error",
                        failure_detail=f"reset: {type(e).__name__}: {e}", sim_s=0.0,
                        wall_s=time.perf_counter() - t0)
        truth = _Truth(env)
        truth()  # the scene as the first frame shows it
        start = placement(np.linalg.inv(env.receptacle_pose) @ truth.box[0])
        env.control_listeners.append(truth)
        cell = Cell(env.observe, env.command, 1.0 / env.task.cell.control_hz, env.background_depth())
        policy = push = fault = None
        sampler = None
        ok, reason, detail = False, "", ""
        sim0 = env.elapsed_s
        with contextlib.ExitStack() as stack:
            stack.callback(env.control_listeners.remove, truth)
            if cfg.fault.one_in:
                fault = Fault(cfg.fault, seed)
                env.control_listeners.append(fault)
                stack.callback(env.control_listeners.remove, fault)
            try:
                policy = self.factory(cell, self.models(), cfg.task, seed, cfg.policy)
                if cfg.disturbance.enabled:
                    push = Push(env, policy, cfg.disturbance, seed)
                    env.control_listeners.append(push)
                    stack.callback(env.control_listeners.remove, push)
                if cfg.record_video:
                    sampler = stack.enter_context(CameraSampler(env, extra=lambda: _drawn(policy)))
                with env.policy_step():
                    policy.run()
                env.hold(env.task.settle_s)
                if not np.isfinite(env.object_pose).all():  # PhysX diverged: no verdict to trust
                    raise FloatingPointError("the object's simulated pose is not finite")
                ok, reason = env.verdict()
            except MotionFailure as failure:
                reason, detail = env.blame(failure.reason, str(failure))
            except YodoError as e:
                perception = policy is None or policy.phase == "perception"
                reason = getattr(e, "failure_reason", None) or ("perception_failed" if perception else "error")
                reason, detail = env.blame(reason, str(e))
            except Exception as e:  # a fault (PhysX, NaN, a bug): data, with its message, not the job's end
                reason, detail = "error", f"{type(e).__name__}: {e}"
        record.update(
            receptacle=env.episode.receptacle["name"],
            demo_strategy=self.demo.meta.get("strategy") if self.demo is not None else None,
            start_placement=start,
            demo_start_placement=placement(self.demo.start) if self.demo is not None else None,
            success=bool(ok),
            failure_reason=None if ok else reason, failure_detail=detail,
            sim_s=env.elapsed_s - sim0, wall_s=time.perf_counter() - t0,
            disturbance=None if push is None else push.record(),
            fault=None if fault is None else fault.record())
        if policy is not None:
            record.update(stopped_phase=policy.phase, subgoal=int(policy.subgoal),
                          subgoals=len(policy.look.targets) if policy.look is not None else None,
                          phases=policy.timings,
                          last_inch_s=policy.last_inch_s,
                          polarity_look=getattr(policy, "polarity_look", None),
                          tracker_dropped_s=getattr(policy, "_tracker_dropped_s", None),
                          slip_deg=getattr(policy, "slip_deg", None),
                          **_start_errors(env, policy, truth),
                          **_tracker_errors(env, policy, truth),
                          **_belief_errors(env, policy, truth))
        if sampler is not None:
            record["video"] = str(_write_video(sampler, Path(cfg.out), k))
        return record


def _drawn(policy) -> tuple:
    """What a trial's video draws at a frame: the tracked box and the sub-goal's box."""
    look = getattr(policy, "look", None)
    if look is None:
        return None
    tracked = policy.tracked[-1][1] if policy.tracked else look.start.world_T_box
    goal = look.targets[max(policy.subgoal, 0)] if policy.subgoal >= 0 else None
    return tracked, goal, np.asarray(look.start.extents)


def _write_video(sampler, out: Path, k: int) -> Path:
    from yodo.trials.video import write_gif

    path = out.parent / f"{out.stem}_videos" / f"trial{k}.gif"
    return write_gif(path, sampler.rows)


def run_trials(cfg: TrialsConfig) -> list[dict]:
    from yodo.sim.oracle_stage import frozen_heap

    setting = Setting(cfg)
    names = instance_list(cfg)
    records = []
    try:
        with frozen_heap():
            for i, name in enumerate(names):
                setting.select(name)
                for k in range(cfg.trials):
                    r = setting.trial(k)
                    records.append(r)
                    log.info("%s %s %s %s (%d/%d) trial %d/%d: %s%s (%.1f s sim, %.1f s wall)", cfg.method,
                             cfg.task, setting_name(cfg.tolerance_mm, cfg.obstacle), name, i + 1, len(names),
                             k + 1, cfg.trials, "success" if r["success"] else "failure",
                             "" if r["success"] else f" ({r['failure_reason']}: {r['failure_detail'][:200]})",
                             r["sim_s"], r["wall_s"])
    finally:
        setting.env.close()
    return records


def run_stage(cfg: TrialsConfig) -> None:
    records = run_trials(cfg)
    atomic_write_text(cfg.out, "".join(json.dumps(r) + "\n" for r in records))
    log.info("%s %s %s %s: %d/%d -> %s", cfg.method, cfg.task,
             setting_name(cfg.tolerance_mm, cfg.obstacle), ",".join(instance_list(cfg)),
             sum(r["success"] for r in records), len(records), cfg.out)


def read_records(path: str | Path) -> list[dict]:
    """One setting's records; a missing or corrupt file names the rule that writes it."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing trial records {path} (produced by rule 'trials')")
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ArtifactError(f"corrupt trial records {path}: {e} (rerun rule 'trials')") from None
