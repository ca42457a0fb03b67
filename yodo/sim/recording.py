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

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yodo.errors import ArtifactError
from yodo.io import atomic_write_bytes
from yodo.observation import Frame, Intrinsics, Observation

DEPTH_STEP_M = 5e-5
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
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write_bytes(path, buf.getvalue())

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


def _depth_code(depth: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(depth) / DEPTH_STEP_M), 0, 65535).astype(np.uint16)


def _depth_decode(code: np.ndarray) -> np.ndarray:
    return (code.astype(np.float32) * np.float32(DEPTH_STEP_M)).astype(np.float32)


def record_oracle_episode(env, *, seed: int, options: dict, oracle_cfg=None) -> CellRecording:
    """Reset env with (seed, options), run the privileged oracle, and record the cell camera
    at its rate from the first control step to the end of the episode (release, retreat and
    settling included)."""
    from yodo.sim.oracle import Oracle, OracleConfig

    env.reset(seed=seed, options=options)
    oracle = Oracle(env, oracle_cfg or OracleConfig(seed=seed))
    background = env.background_depth()
    rate = env.task.camera.rate_hz
    period = 1.0 / rate
    rows: list[tuple] = []
    spec = env.agent.spec
    first: dict = {}

    def sample() -> None:
        now = env.elapsed_s
        if rows and now - rows[-1][0] < period - 1e-6 * period:
            return
        obs = env.observe()
        f = obs.frame
        camera, _ = env._camera
        seen = f.segmentation == camera.actor_ids()["object"]
        if not rows:
            first["mask"] = seen
            first["K"], first["T"] = f.intrinsics, f.world_T_camera
        rows.append((now, f.gray, f.depth, obs.arm_qpos, obs.gripper_opening_m,
                     env.agent.gripper.opening_target, env.object_pose, oracle.phase,
                     int(seen.sum())))

    sample()  # frame 0: the object at rest, the robot at home
    env.control_listeners.append(sample)
    try:
        result = oracle.run()
    finally:
        env.control_listeners.remove(sample)
    cols = list(zip(*rows))
    inst = env.episode.instance
    meta = dict(task=env.task_name, instance=inst["name"], seed=int(seed),
                obstacle=bool(env.task.obstacle), tolerance_mm=options.get("clearance_mm"),
                receptacle=env.episode.receptacle["name"], rate_hz=float(rate),
                half_stroke_m=float(spec.half_stroke_m),
                oracle_success=bool(result["success"]),
                oracle_failure=result["failure_reason"])
    return CellRecording(
        meta=meta, intrinsics=first["K"], world_T_camera=np.asarray(first["T"], np.float64),
        # Depth as the disk keeps it, so a fresh recording and a loaded one replay the same.
        background=_depth_decode(_depth_code(background)), gray=np.stack(cols[1]),
        depth=_depth_decode(_depth_code(np.stack(cols[2]))), t=np.asarray(cols[0], np.float64),
        arm_q=np.stack(cols[3]), opening_m=np.asarray(cols[4], np.float64),
        opening_cmd_m=np.asarray(cols[5], np.float64), object_pose=np.stack(cols[6]),
        phase=np.asarray(cols[7]), mask0=first["mask"], visible_px=np.asarray(cols[8]),
        bounds=np.asarray(inst["bounds_m"], np.float64))
