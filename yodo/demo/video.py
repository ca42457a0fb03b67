"""One demonstration as the method sees it: the cell camera's gray + depth video, its calibration,
a background frame without the object, and what is known of the scene (the demo object's name,
a TRAINING object whose CAD model is known, and the receptacle's kind and model).

A teleoperated demo also carries the robot's joints and gripper opening per frame, as a real
robot's log would; a human demo has none (``arm_q`` is None). The demo's ground truth lives in a
separate file (``ground_truth.npz``, written by ``yodo.sim.demonstrator``) that only scoring
reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yodo.io import decode_depth, encode_depth, read_npz, write_npz
from yodo.observation import Frame, Intrinsics, Observation

RULE = "record_demo"


@dataclass
class DemoVideo:
    meta: dict  # task, strategy, demonstrator, object (instance name), category, receptacle, kind, rate_hz
    intrinsics: Intrinsics
    world_T_camera: np.ndarray
    background: np.ndarray  # (H, W) float32: the cell without the object (and without the hand)
    gray: np.ndarray  # (N, H, W) uint8
    depth: np.ndarray  # (N, H, W) float32, 0 = missing
    t: np.ndarray  # (N,) seconds
    arm_q: np.ndarray | None = None  # (N, 7), teleop only
    opening_m: np.ndarray | None = None  # (N,) measured pad gap, teleop only
    opening_cmd_m: np.ndarray | None = None  # (N,) commanded finger half-opening, teleop only

    def __len__(self) -> int:
        return len(self.t)

    @property
    def robot(self) -> bool:
        """Whether the robot is the demonstrator (its joints are known per frame)."""
        return self.arm_q is not None

    def frame(self, i: int) -> Frame:
        return Frame(self.gray[i], self.depth[i], np.zeros(self.gray[i].shape, np.int32),
                     self.intrinsics, self.world_T_camera, float(self.t[i]))

    def observation(self, i: int) -> Observation:
        if not self.robot:
            raise ValueError("a human demonstration has no joint states")
        return Observation(self.frame(i), self.arm_q[i], float(self.opening_m[i]),
                           float(self.t[i]))

    def save(self, path: str | Path) -> Path:
        K = self.intrinsics
        arrays = dict(meta=np.array(repr(self.meta)),
                      intrinsics=np.array([K.fx, K.fy, K.cx, K.cy, K.width, K.height], np.float64),
                      world_T_camera=self.world_T_camera, background=encode_depth(self.background),
                      gray=self.gray, depth=encode_depth(self.depth), t=self.t)
        if self.robot:
            arrays.update(arm_q=self.arm_q, opening_m=self.opening_m,
                          opening_cmd_m=self.opening_cmd_m)
        return write_npz(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "DemoVideo":
        import ast

        from yodo.errors import ArtifactError

        a = read_npz(path, what="demo video", produced_by=RULE)
        try:
            k = a["intrinsics"]
            return cls(meta=ast.literal_eval(str(a["meta"])),
                       intrinsics=Intrinsics(*map(float, k[:4]), int(k[4]), int(k[5])),
                       world_T_camera=a["world_T_camera"],
                       background=decode_depth(a["background"]), gray=a["gray"],
                       depth=decode_depth(a["depth"]), t=a["t"], arm_q=a.get("arm_q"),
                       opening_m=a.get("opening_m"), opening_cmd_m=a.get("opening_cmd_m"))
        except (KeyError, ValueError, SyntaxError) as e:
            raise ArtifactError(f"corrupt demo video {path}: {e!r} (rerun rule '{RULE}')") from None
