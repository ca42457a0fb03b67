"""Cell episodes recorded from the static camera at its rate, with their ground truth beside them.

A recording holds what a method in the cell sees (gray, depth, the camera's calibration, the
arm's joints, the gripper's measured and commanded opening) and, apart, what only scoring may
read: the object's true pose per frame, the episode's phase, frame 0's object mask, the object's
box. The in-cell tracker benchmark replays them (``yodo.bench.tracker_cell``), so a tracker is
measured on the frames its consumer will feed it, not on a synthetic stand-in.

Frames are sampled by a control listener of the env (``YodoTaskEnv.control_listeners``) on
simulated time, so a recording is the same on any host. On disk: one compressed ``.npz``, depth
in 0.05 mm steps (uint16, up to 3.2 m; the camera reads 0.3-1.5 m), written atomically.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yodo.errors import ArtifactError
from yodo.io import decode_depth as _depth_decode, encode_depth as _depth_code, stored_depth, write_npz
from yodo.observation import Frame, Intrinsics, Observation

PHASES = ("approach", "grasp", "transport", "last_inch")


@dataclass
class CellRecording:
    meta: dict  # task, instance, seed, obstacle, tolerance_mm, oracle outcome, rate_hz
    intrinsics: Intrinsics
    world_T_camera: np.ndarray
    background: np.ndarray  # (H, W) float32: the static cell, no object, no robot
    gray: np.ndarray  # (N, H, W) uint8
    depth: np.ndarray  # (N, H, W) float32, 0 = missing
    t: np.ndarray  # (N,) simulated seconds
    arm_q: np.ndarray  # (N, 7)
    opening_m: np.ndarray  # (N,) measured gap between the pads
    opening_cmd_m: np.ndarray  # (N,) commanded finger half-opening
    # Ground truth, for scoring only:
    object_pose: np.ndarray  # (N, 4, 4) world_T_object
    phase: np.ndarray  # (N,) str, one of PHASES
    mask0: np.ndarray  # (H, W) bool: the object's pixels in frame 0
    visible_px: np.ndarray  # (N,) int: how many pixels show the object
    bounds: np.ndarray  # (2, 3) object-frame box

    def __len__(self) -> int:
        return len(self.t)

    def frame(self, i: int) -> Frame:
        """Frame i as the camera gave it (no segmentation: a real sensor gives none)."""
        return Frame(self.gray[i], self.depth[i], np.zeros(self.gray[i].shape, np.int32),
                     self.intrinsics, self.world_T_camera, float(self.t[i]))

    def observation(self, i: int) -> Observation:
        return Observation(self.frame(i), self.arm_q[i], float(self.opening_m[i]),
                           float(self.t[i]))

    # -- disk ---------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        K = self.intrinsics
        arrays = dict(
            meta=np.array(repr(self.meta)),
            intrinsics=np.array([K.fx, K.fy, K.cx, K.cy, K.width, K.height], np.float64),
            world_T_camera=self.world_T_camera, background=_depth_code(self.background),
            gray=self.gray, depth=_depth_code(self.depth), t=self.t, arm_q=self.arm_q,
            opening_m=self.opening_m, opening_cmd_m=self.opening_cmd_m,
            object_pose=self.object_pose, phase=self.phase.astype(str), mask0=self.mask0,
            visible_px=self.visible_px, bounds=self.bounds)
        return write_npz(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "CellRecording":
        import ast

        path = Path(path)
        if not path.is_file():
            raise ArtifactError(f"missing cell recording {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                a = {k: z[k] for k in z.files}
            k = a["intrinsics"]
            return cls(meta=ast.literal_eval(str(a["meta"])),
                       intrinsics=Intrinsics(*map(float, k[:4]), int(k[4]), int(k[5])),
                       world_T_camera=a["world_T_camera"],
                       background=_depth_decode(a["background"]), gray=a["gray"],
                       depth=_depth_decode(a["depth"]), t=a["t"], arm_q=a["arm_q"],
                       opening_m=a["opening_m"], opening_cmd_m=a["opening_cmd_m"],
                       object_pose=a["object_pose"], phase=a["phase"], mask0=a["mask0"],
                       visible_px=a["visible_px"], bounds=a["bounds"])
        except (OSError, KeyError, ValueError, SyntaxError, zipfile.BadZipFile) as e:
            raise ArtifactError(f"corrupt cell recording {path}: {e}") from None


class CameraSampler:
    """A control listener that samples the cell camera at its rate on simulated time, from the
    first control step on; with it, ``rows`` gets one ``Sample`` per frame (``extra()``'s value
    beside it: what the recorder wants to know of that moment, e.g. the oracle's phase)."""

    def __init__(self, env, extra=lambda: None):
        self.env, self.extra = env, extra
        self.period = 1.0 / env.task.camera.rate_hz
        self.rows: list[Sample] = []

    def __call__(self) -> None:
        env = self.env
        now = env.elapsed_s
        if self.rows and now - self.rows[-1].t < self.period - 1e-6 * self.period:
            return
        obs = env.observe()
        camera, _ = env._camera
        seen = obs.frame.segmentation == camera.actor_ids()["object"]
        self.rows.append(Sample(now, obs.frame, obs.arm_qpos, obs.gripper_opening_m,
                                env.agent.gripper.opening_target, env.object_pose, seen,
                                self.extra()))

    def __enter__(self) -> "CameraSampler":
        self()  # frame 0: the scene as it stands before anything moves
        self.env.control_listeners.append(self)
        return self

    def __exit__(self, *exc) -> None:
        self.env.control_listeners.remove(self)

    def column(self, name: str) -> np.ndarray:
        return np.asarray([getattr(r, name) for r in self.rows])

    def images(self) -> tuple[np.ndarray, np.ndarray]:
        """(gray, depth) stacks, depth as the disk keeps it (``yodo.io.stored_depth``)."""
        return (np.stack([r.frame.gray for r in self.rows]),
                stored_depth(np.stack([r.frame.depth for r in self.rows])))


@dataclass
class Sample:
    t: float
    frame: Frame
    arm_q: np.ndarray
    opening_m: float
    opening_cmd_m: float
    object_pose: np.ndarray
    object_mask: np.ndarray
    extra: object


def record_oracle_episode(env, *, seed: int, options: dict, oracle_cfg=None) -> CellRecording:
    """Reset env with (seed, options), run the privileged oracle, and record the cell camera
    at its rate from the first control step to the end of the episode (release, retreat and
    settling included)."""
    from yodo.sim.oracle import Oracle, OracleConfig

    env.reset(seed=seed, options=options)
    oracle = Oracle(env, oracle_cfg or OracleConfig(seed=seed))
    background = env.background_depth()
    spec = env.agent.spec
    with CameraSampler(env, extra=lambda: oracle.phase) as sampler:
        result = oracle.run()
    rows = sampler.rows
    inst = env.episode.instance
    meta = dict(task=env.task_name, instance=inst["name"], seed=int(seed),
                obstacle=bool(env.task.obstacle), tolerance_mm=options.get("clearance_mm"),
                receptacle=env.episode.receptacle["name"], rate_hz=float(env.task.camera.rate_hz),
                half_stroke_m=float(spec.half_stroke_m),
                oracle_success=bool(result["success"]),
                oracle_failure=result["failure_reason"])
    gray, depth = sampler.images()
    return CellRecording(
        meta=meta, intrinsics=rows[0].frame.intrinsics,
        world_T_camera=np.asarray(rows[0].frame.world_T_camera, np.float64),
        background=stored_depth(background), gray=gray, depth=depth,
        t=sampler.column("t").astype(np.float64), arm_q=sampler.column("arm_q"),
        opening_m=sampler.column("opening_m").astype(np.float64),
        opening_cmd_m=sampler.column("opening_cmd_m").astype(np.float64),
        object_pose=sampler.column("object_pose"), phase=sampler.column("extra"),
        mask0=rows[0].object_mask,
        visible_px=np.asarray([int(r.object_mask.sum()) for r in rows]),
        bounds=np.asarray(inst["bounds_m"], np.float64))
