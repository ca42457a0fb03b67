"""kPAM, kPAM 2.0 and DON in the cell (paper Sec. V-B), and their BC variants.

All four share the paper method's machinery (``yodo.policy.yodo_policy``) except where they
differ from it:
- **Perception.** The first frame's object segment (the same segmentation as Ours) and the
  keypoints of the method's detector (``Models.keypoints.detect``): the keypoint net's (kPAM,
  kPAM 2.0), or the demo's keypoints matched by their descriptors (DON, ``yodo.baselines.don``). The object's frame comes from them: the centre midway between the
  two keypoints, z along the axis they span (kPAM 2.0: along its predicted orientations), the
  length their distance, the radius the 95th percentile of the segment's distances from that
  axis. The shared grasp module proposes the grasps in that frame.
- **The object is a virtual link of the hand** from the grasp on: the detected pose carried
  rigidly by the hand's kinematics, no tracker (the kinematic assumption of both methods).
- **kPAM, kPAM 2.0, DON:** the goal is the task's keypoint optimisation (``goal.py``, costs in
  ``conf/kpam/<task>.yaml``) against the receptacle's estimated pose; the targets are a
  pre-goal, the task file's approach steps and the goal (``GoalResult.waypoints``): RRT* to the
  pre-goal in the same perceived collision world, then straight lines in, release. No force feedback. A goal the optimiser cannot satisfy is the
  recorded failure ``goal_infeasible``.
- **kPAM BC, kPAM 2.0 BC, DON BC:** the parsed demo that Ours follows, with the correspondence from the
  keypoints instead of NUNOCS (``keypoint_trajectory``), and the same CatBC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yodo.baselines.kpam.detect import Detection
from yodo.observation import Observation
from yodo.perception.segmentation import Segment
from yodo.planning.motion import MotionFailure
from yodo.policy.first_look import (FirstLook, carry_between_receptacles, complete_look,
                                    perceive_receptacle)
from yodo.policy.observe import segment_start
from yodo.policy.reprojection import DemoTrajectory, place_anchors
from yodo.policy.yodo_policy import YodoPolicy, YodoPolicyConfig

VARIANTS = ("kpam", "kpam2", "don")  # don: DON's matched keypoints (yodo.baselines.don.match)


@dataclass
class KpamPolicyConfig(YodoPolicyConfig):
    variant: str = "kpam"  # kpam | kpam2 | don
    bc: bool = False  # follow the parsed demo with CatBC instead of the optimised goal
    radius_percentile: float = 95.0


@dataclass
class KeypointStart:
    """The start estimate of a keypoint method, in the form the policy's machinery reads."""

    segment: Segment
    detection: Detection
    world_T_box: np.ndarray
    extents: np.ndarray


def _perpendicular(z: np.ndarray) -> np.ndarray:
    e = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = e - z * (e @ z)
    return x / np.linalg.norm(x)


def keypoint_frame(det: Detection, points_world: np.ndarray, variant: str,
                   radius_percentile: float = 95.0) -> tuple[np.ndarray, np.ndarray]:
    """(world_T_box, extents) of the object as its keypoints and segment show it."""
    p0, p1 = det.points_world
    pair = p1 - p0
    length = float(np.linalg.norm(pair))
    if length < 1e-4:
        raise MotionFailure("perception_failed", "the two keypoints coincide")
    z = pair / length
    if variant == "kpam2" and det.axes_world is not None:
        a = det.axes_world.sum(axis=0)
        if np.linalg.norm(a) > 1e-6:
            z = a / np.linalg.norm(a)
    centre = (p0 + p1) / 2
    d = np.asarray(points_world, np.float64) - centre
    radial = np.linalg.norm(d - np.outer(d @ z, z), axis=1)
    r = float(np.percentile(radial, radius_percentile)) if len(radial) else 0.01
    x = _perpendicular(z)
    T = np.eye(4)
    T[:3, :3] = np.c_[x, np.cross(z, x), z]
    T[:3, 3] = centre
    return T, np.array([2 * r, 2 * r, length])


def keypoint_trajectory(demo: DemoTrajectory, test_length: float) -> tuple[np.ndarray, np.ndarray]:
    """(receptacle_T_box targets (K, 4, 4), test anchors (K, 3)): the demo's sub-goals carried to
    the test object through its keypoints. Both keypoints lie on the axis at the box's two ends,
    so an anchor's place along the axis goes over as its fraction of the length between them;
    across the axis the keypoints say nothing, and the anchor keeps the demo's offset."""
    a = demo.anchors_box
    h = float(demo.extents[2])
    along = (a[:, 2] + h / 2) / h
    anchor_test = np.c_[a[:, :2], (along - 0.5) * test_length]
    return place_anchors(demo, anchor_test), anchor_test


class KpamPolicy(YodoPolicy):
    def __init__(self, cell, models, task: str, cfg: KpamPolicyConfig):
        from yodo.baselines.keypoints import names
        from yodo.baselines.kpam.goal import load_task_spec

        if cfg.tracking or cfg.finger_centring:
            raise ValueError("kPAM carries the object as a virtual link: no tracking, no finger centring")
        if cfg.variant not in VARIANTS:
            raise ValueError(f"unknown kPAM variant {cfg.variant!r}")
        super().__init__(cell, models, task, cfg)
        model = models.keypoints
        if model is None or model.variant != cfg.variant:
            raise ValueError(f"{cfg.variant} needs its own keypoint model")
        self.goal_spec = None if cfg.bc else load_task_spec(task, names(model.category))

    def _first_look(self, obs: Observation) -> FirstLook:
        from yodo.baselines.kpam.goal import solve_goal

        cfg, m = self.cfg, self.models
        frame, seg = segment_start(obs, self.cell.background_depth, self.masker, cfg.observe)
        det = m.keypoints.detect(frame, seg.mask)
        box, extents = keypoint_frame(det, seg.points_world, cfg.variant, cfg.radius_percentile)
        start = KeypointStart(seg, det, box, extents)
        rec = perceive_receptacle(frame, seg.mask, m.receptacle_mesh, m.receptacle_kind,
                                  tray=self._tray, cfg=cfg.observe)
        if cfg.bc:
            targets_rec, anchors = keypoint_trajectory(m.demo, float(extents[2]))
            targets_rec = carry_between_receptacles(targets_rec, m.demo, m.receptacle_kind,
                                                    m.receptacle_params, m.demo_receptacle_params)
        else:
            goal = solve_goal(self.goal_spec, det.points_world, det.axes_world,
                              variant="kpam2" if cfg.variant == "kpam2" else "kpam",
                              world_T_receptacle=rec, receptacle_kind=m.receptacle_kind,
                              receptacle_params=m.receptacle_params,
                              object_radius_m=float(extents[0]) / 2, seed=cfg.seed)
            if not goal.feasible:
                raise MotionFailure("goal_infeasible", goal.message)
            world = np.stack([W @ box for W in goal.waypoints])
            targets_rec = np.einsum("ij,njk->nik", np.linalg.inv(rec), world)
            anchors = np.zeros((len(world), 3))
        return complete_look(start, frame, rec, targets_rec, anchors, task=self.task,
                             receptacle_mesh=m.receptacle_mesh, spec=self.spec, tray=self._tray)
