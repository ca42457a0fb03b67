"""The model-free tracker as a policy runs it in the cell: on Observations, with the robot as a
prior (paper Sec. IV-B; the paper's robot knew its joints too).

Per frame, from what the Observation and the policy's own command say:
- the robot's pixels (`robot_mask.RobotMasker`, from the kinematics at the measured joints and
  opening) are kept out of the object, in the region the tracker looks at;
- while the fingers hold the object (commanded closed and stopped on something), the hand's
  pose from the kinematics goes to the tracker: the object is predicted to move with the hand,
  the image corrects it, and a frame the image cannot fit keeps the hand's prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from yodo.errors import require
from yodo.observation import Observation
from yodo.perception.robot_mask import RobotMasker
from yodo.perception.tracker import Tracker, TrackerConfig, TrackResult, validate as validate_tracker


@dataclass
class CellTrackingConfig:
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    robot_filter: bool = True
    hand_prior: bool = True
    # A pixel is the robot's unless its surface is this far in front of the posed links ...
    robot_front_tol_m: float = 0.001
    # ... or when its point is within this of a link (the compliance device shifts the hand).
    # Every millimetre more cuts the object's own points beside the pads, on the pads' side:
    # the gears' last inch, 14 episodes, 0.28 mm lateral at 1 mm, 0.33 at 1.5 mm (front 2 mm).
    robot_margin_m: float = 0.001
    # The robot mask covers the object's box at its predicted pose padded by this (as far as a
    # step looks: the slide search's reach).
    look_margin_m: float = 0.03
    # Held: the fingers commanded closed and stopped at least this far apart.
    hold_min_gap_m: float = 0.001


def validate(cfg: CellTrackingConfig, prefix: str = "tracking") -> None:
    validate_tracker(cfg.tracker, prefix=f"{prefix}.tracker" if prefix else "tracker")
    for name in ("robot_front_tol_m", "robot_margin_m", "look_margin_m", "hold_min_gap_m"):
        v = getattr(cfg, name)
        require(np.isfinite(v) and v >= 0, f"{prefix}.{name}" if prefix else name,
                f"must be >= 0, got {v!r}")


def holds_object(commanded_half_opening_m: float, opening_m: float, *,
                 min_gap_m: float = 0.001) -> bool:
    """Whether the fingers hold something: commanded (nearly) shut, yet stopped apart."""
    return commanded_half_opening_m < min_gap_m / 2 and opening_m > min_gap_m


class CellTracker:
    """`start(obs, mask, pose)` once, then `step(obs, holding=...)` per frame."""

    def __init__(self, cfg: CellTrackingConfig | None = None, *, background_depth=None,
                 spec=None):
        self.cfg = cfg or CellTrackingConfig()
        validate(self.cfg)
        self.tracker = Tracker(self.cfg.tracker, background_depth=background_depth)
        self.masker = RobotMasker(spec, front_tol_m=self.cfg.robot_front_tol_m,
                                  margin_m=self.cfg.robot_margin_m)

    def hand_pose(self, obs: Observation) -> np.ndarray:
        """world_T_tcp from the measured joints (the compliance device taken at rest)."""
        q = self.masker.full_q(obs.arm_qpos, obs.gripper_opening_m)
        return self.masker.model.link_pose(q, "tcp")

    def start(self, obs: Observation, mask, world_T_object, *, bounds=None) -> TrackResult:
        return self.tracker.start(obs.frame, mask, world_T_object, bounds=bounds)

    def step(self, obs: Observation, *, holding: bool) -> TrackResult:
        cfg = self.cfg
        hand = self.hand_pose(obs) if holding and cfg.hand_prior else None
        mask = None
        if cfg.robot_filter:
            roi = self.tracker.image_roi(obs.frame, self.tracker.predict(hand), cfg.look_margin_m)
            if roi is not None:
                mask = ~self.masker.mask(obs.frame, obs.arm_qpos, obs.gripper_opening_m, roi)
        return self.tracker.step(obs.frame, mask, world_T_hand=hand)
