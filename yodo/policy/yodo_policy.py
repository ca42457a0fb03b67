"""The paper's method in the cell, one step after another (Fig. 2, Alg. 1): Ours, and Ours with
the tracker off (Ours-no-tracking).

1. First look (``first_look``): the start estimate, the receptacle's pose, the virtual target
   trajectory in the world, task-relevant grasps and the planning world, from one frame.
2. Grasp: the first candidate whose pre-grasp, descent and lift are reachable and from whose
   expected hold a keypose goal is reachable; close, lift. A lying cell whose ends the first
   look saw edge on is turned in the hand until an end faces the camera and looked at again
   (``_look_at_the_ends``); turned over, it is set down and grasped anew where its grasp has no
   goal the other way round.
3. In-hand pose: the pre-grasp estimate carried by the hand. Ours moves it by the tracker's
   change of the hold in the hand's frame (started on the first frame's mask and pose) across
   the closing of the fingers and from the keypose on, where that change exceeds the tracker's
   own error (``_refer``, ``_moved_hold``), and by a tilt past ``hold_slip_deg`` from the lift
   to the keypose (``_slip``); once the fingers have closed it centres it between the pads
   along the closing axis, from their joint states (``_centre_between_fingers``).
   Ours-no-tracking carries it rigidly.
4. Long-range motion: RRT* to the keypose (sub-goal 0), in the perceived planning world.
5. CatBC: per sub-goal, the TCP pose that puts the object (as the hand holds it now) on the
   sub-goal, reached by damped-least-squares steering (``ArmMotion.move_line``). Of each
   sub-goal's symmetric equivalents, upright hand first, then nearest, the first with IK
   (``catbc.choose_goal``); at the keypose, collision-free and with a reachable way in.
6. Release, retreat.

Timing: the camera runs at its rate on simulated time, and a frame's tracking result becomes
usable ``tracker_latency_s`` of simulated time after the frame (the controller always uses the
latest usable one), so a run is the same on any host however long the tracker takes here.

Everything comes through ``Cell`` (observe, command): camera frames and joint states in,
joint targets out. The trial runner wraps the run in the env's ground-truth guard.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from yodo.errors import YodoError
from yodo.observation import Observation
from yodo.perception.cell_tracking import CellTracker, CellTrackingConfig, holds_object
from yodo.perception.cloud import HALF_TURN, backproject, invert, transform
from yodo.perception.robot_mask import RobotMasker
from yodo.planning.motion import ArmMotion, MotionFailure
from yodo.policy.catbc import GOAL_FLIP, choose_goal, continuous, symmetric_goals
from yodo.policy.first_look import FirstLook, first_look
from yodo.policy.observe import ObserveConfig, robot_free
from yodo.policy.reprojection import DemoTrajectory
from yodo.robot.cell_urdf import GripperSpec
from yodo.robot.collision import CollisionChecker, Obstacle, obstacles_from
from yodo.robot.kinematics import IKConfig, shared_arm_model

PHASES = ("perception", "grasp", "planning", "catbc")


def hold_change(seen_then: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, Rotation]:
    """How the tracker's hold (tcp_T_box) moved from seen_then to seen, in the hand's frame: the
    shift of the box's centre and the least rotation of its axis (category z). Not in the box's
    own frame: the tracker's box and the policy's differ by a turn about the object's axis (the
    tracker does not see that turn, and it wanders as the hold is re-measured), and a change
    taken in the box's frame turns with it, a tilt or a shift the wrong way (docs/trials.md,
    "A slip on the way")."""
    turn = Rotation.align_vectors(seen[None, :3, 2], seen_then[None, :3, 2])[0]
    return seen[:3, 3] - seen_then[:3, 3], turn


def end_to_camera_yaw(world_T_box: np.ndarray, camera_xyz: np.ndarray) -> float:
    """The turn about the vertical through a lying box's centre (radians, the smaller of the
    two, |turn| <= 90 degrees) that points one of its ends at the camera: its axis then lies
    in the vertical plane through the camera."""
    axis, ray = world_T_box[:3, 2], np.asarray(camera_xyz, np.float64) - world_T_box[:3, 3]
    phi = np.arctan2(ray[1], ray[0]) - np.arctan2(axis[1], axis[0])
    return float((phi + np.pi / 2) % np.pi - np.pi / 2)


@dataclass
class YodoPolicyConfig:
    tracking: bool = True  # False: Ours-no-tracking
    pregrasp_height_m: float = 0.06
    lift_height_m: float = 0.08
    speed_m_s: float = 0.06  # free space
    insert_speed_m_s: float = 0.01  # where the object comes near the receptacle
    near_m: float = 0.01  # "near": the object's box this close to the receptacle's model
    grasp_close_s: float = 0.6
    release_s: float = 0.4
    arrive_s: float = 0.2
    retreat_m: float = 0.05
    planner_budget_s: float = 3.0
    symmetry_step_deg: float = 5.0
    # Sub-goals whose way in is checked for IK when choosing among symmetric equivalents.
    path_checks: int = 8
    limit_room_rad: float = 0.1
    contact_margin_m: float = 0.0005  # the hand from the receptacle's parts while in contact
    # A tracked sub-goal missed by more than this is steered to again from the new hold.
    servo_tolerance_m: float = 2e-4
    servo_iterations: int = 1
    # From the keypose on, the hold follows the tracker's change since the keypose.
    track_last_inch: bool = True
    # The tracker's change of the hold that is taken for a move of the object in the hand:
    # smaller ones are within its error (0.4-0.6 mm across a gear at the keypose).
    hold_deadband_m: float = 0.001
    hold_deadband_deg: float = 2.0
    # A change of the hold past this is the tracker's, not the object's: it is dropped for the
    # trial and the hold goes back to the one it moved from (docs/trials.md). A cell stood up
    # pivots in the fingers by 20 degrees and more over the last inch, tracked to 0.5 degrees
    # ("A slip on the way"): the tilt's bound is past that.
    hold_max_shift_m: float = 0.01
    hold_max_tilt_deg: float = 45.0
    # A tilt of the hold from the lift to the keypose past this, as the tracker sees it with the
    # arm still at the keypose, is the object's slip in the fingers, not the tracker's error: a
    # lying cell turned upright pivots 7-19 degrees where the tracker stays 0.1-3.6 degrees off
    # (docs/trials.md, "A slip on the way"). None: the hold is held rigid from lift to keypose.
    hold_slip_deg: Optional[float] = 5.0
    # Ours: once the fingers have closed, the object's centre along the closing axis is midway
    # between the pads (the fingers' joint states; every grasp is across the object's middle).
    # The tracker's change there is within its error; the fingers' is not (docs/trials.md).
    finger_centring: bool = True
    # A cell's ends seen again in the hand where the first look saw them edge on (its axis
    # within this of square to the camera's ray): of 45 standing starts, the six whose polarity
    # the first look turned over were all at 66-87 degrees (the true axis), the 23 at 52-64
    # all right (docs/trials.md). The hand turns the lifted cell about the vertical until an
    # end faces the camera, and the polarity stage judges that view. None: no second look.
    polarity_look_deg: Optional[float] = 60.0
    # Fewer of the cell's points in that view than this is no view of it: 94-101 gave wrong
    # answers, 700-1060 right ones.
    polarity_look_points: int = 200
    polarity_look_axis_deg: float = 20.0
    # Where the arm would hide the turned cell, the hand also tries it moved this far (or twice
    # as far) up, nearer the camera or aside (_look_moves).
    look_shift_m: float = 0.1
    tracker_latency_s: float = 0.02  # measured 11-14 ms a frame on one core, rounded up to a step
    camera_rate_hz: float = 10.0
    anchor_transfer: str = "box"
    observe: ObserveConfig = field(default_factory=ObserveConfig)
    tracking_cfg: CellTrackingConfig = field(default_factory=CellTrackingConfig)
    seed: int = 0


# What the method decides, not the policy's settings (yodo.trials.methods).
_FIXED = {"tracking": "the method decides it: method=ours_no_tracking is Ours without the tracker",
          "seed": "each trial's seed decides it (set the trials' seed=)"}
# The settings that must be > 0; every other number of the config must be >= 0.
_POSITIVE = ("pregrasp_height_m", "lift_height_m", "speed_m_s", "insert_speed_m_s",
             "grasp_close_s", "release_s", "planner_budget_s", "symmetry_step_deg", "path_checks",
             "hold_max_shift_m", "hold_max_tilt_deg", "polarity_look_points",
             "polarity_look_axis_deg", "camera_rate_hz")


def validate(cfg: YodoPolicyConfig, prefix: str = "policy") -> None:
    from dataclasses import fields

    from yodo.errors import require
    from yodo.perception.cell_tracking import validate as validate_tracking
    from yodo.perception.segmentation import validate as validate_segmentation
    from yodo.policy.reprojection import TRANSFERS

    default = YodoPolicyConfig()
    for name, why in _FIXED.items():
        require(getattr(cfg, name) == getattr(default, name), f"{prefix}.{name}", why)
    for f in fields(YodoPolicyConfig):
        v = getattr(cfg, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        low = "> 0" if f.name in _POSITIVE else ">= 0"
        require(bool(np.isfinite(v)) and (v > 0 if f.name in _POSITIVE else v >= 0),
                f"{prefix}.{f.name}", f"must be {low}, got {v!r}")
    require(cfg.anchor_transfer in TRANSFERS, f"{prefix}.anchor_transfer",
            f"must be one of {', '.join(TRANSFERS)}, got {cfg.anchor_transfer!r}")
    validate_segmentation(cfg.observe.segmentation, f"{prefix}.observe.segmentation")
    validate_tracking(cfg.tracking_cfg, f"{prefix}.tracking_cfg")


@dataclass
class Cell:
    """What the policy reaches the cell through: frames and joint states, joint targets."""

    observe: Callable[[], Observation]
    command: Callable[[np.ndarray, float], None]
    control_period_s: float
    background_depth: np.ndarray  # the empty cell, captured once before the object is placed


@dataclass
class Models:
    """What the method knows beforehand: the category's NUNOCS model (a baseline: its own
    model, ``keypoints``), the parsed demo (None for kPAM, which has none) and the receptacle's
    CAD model (mesh in its own frame, kind, manifest parameters)."""

    nunocs: object
    demo: DemoTrajectory | None
    receptacle_mesh: trimesh.Trimesh
    receptacle_kind: str
    receptacle_params: dict
    receptacle_parts: list = field(default_factory=list)  # its convex collision parts (CAD)
    # The demo's receptacle's parameters (a training receptacle's CAD): where they differ from
    # the test one's (a tray of another length), the demo's poses are carried between the two
    # receptacles' task frames (assets.receptacles.task_frame).
    demo_receptacle_params: dict | None = None
    keypoints: object = None  # kPAM's keypoint net (baselines.kpam.detect.KeypointModel)


@functools.lru_cache(maxsize=2)
def _masker(spec: GripperSpec) -> RobotMasker:
    return RobotMasker(spec)


class YodoPolicy:
    def __init__(self, cell: Cell, models: Models, task: str, cfg: YodoPolicyConfig | None = None):
        if models.demo is not None and models.demo.meta["task"] != task:
            raise YodoError(f"the parsed demo is of {models.demo.meta['task']}, not {task}")
        self.cell, self.models, self.task = cell, models, task
        self.cfg = cfg or YodoPolicyConfig()
        self.spec = GripperSpec()
        self.arm = shared_arm_model(self.spec)
        self.masker = _masker(self.spec)
        self.motion = None
        self.look: FirstLook | None = None
        # What a trial record reports (the runner scores the estimates against the truth):
        self.phase = "perception"
        self.subgoal = -1  # index of the sub-goal being steered to
        self.timings = {p: dict(sim_s=0.0, wall_s=0.0) for p in PHASES}
        self.last_inch_s = None  # simulated seconds from the keypose to the release
        self.marks = {}  # simulated time of the keypose ("keypose") and the release ("release")
        self.beliefs = {}  # the object's pose (world_T_box) the policy acts on, at each mark
        self.tracked: list[tuple[float, np.ndarray]] = []  # (frame time, world_T_box) per result
        self._tracker = None
        self._hand_T_box = None  # the hold the policy acts on: tcp_T_box
        self._seen = None  # the tracker's latest usable hold
        self._reference = None  # (the hold then, the tracker's hold then): see _refer
        self._lifted = None  # (the hold, the tracker's hold) once the fingers closed: see _slip
        self.slip_deg = None  # the hold's tilt from the lift to the keypose, as the tracker saw it
        self._pending = []  # tracker results not yet usable: (ready time, hold)
        self._turned = np.eye(4)  # the tracker's box to the policy's: a half turn once the look turns the cell over
        self._tracker_dropped_s = None  # when a change of hold past belief ended the tracking
        self.polarity_look = None  # what the second look at a cell's ends saw (the trial records it)
        self._next_frame_s = 0.0
        self._now = 0.0
        self._clock = None

    # -- the cell, with the camera and the tracker on simulated time ---------------------------
    def _command(self, q, opening) -> None:
        self.cell.command(q, opening)
        self._now += self.cell.control_period_s
        while self._pending and self._pending[0][0] <= self._now + 1e-9:
            _, hold = self._pending.pop(0)
            if hold is not None:
                self._seen = hold
                if self._reference is not None:
                    self._follow(hold)
        if self._tracker is not None and self._now >= self._next_frame_s - 1e-9:
            self._track()

    def _follow(self, seen: np.ndarray) -> None:
        """The hold the policy acts on moved as the tracker's (``_moved_hold``), unless the
        tracker's change is past what a held object does (``hold_max_*``): then the tracker is
        done with for the trial, and the hold is the one it moved from."""
        base = self._reference[0]
        moved = self._moved_hold(*self._reference, seen)
        tilt = np.degrees(np.arccos(np.clip(base[:3, 2] @ moved[:3, 2], -1.0, 1.0)))
        if self._past_held(np.linalg.norm(moved[:3, 3] - base[:3, 3]), tilt):
            self._hand_T_box, self._reference, self._tracker_dropped_s = base, None, self._now
            self._tracker = None
            return
        self._hand_T_box = moved

    def _past_held(self, shift_m: float, tilt_deg: float) -> bool:
        """Whether a change of the hold is past what a held object does (``hold_max_*``): the
        tracker's, not the object's."""
        return shift_m > self.cfg.hold_max_shift_m or tilt_deg > self.cfg.hold_max_tilt_deg

    def _moved_hold(self, base: np.ndarray, seen_then: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """The hold base moved as the tracker's hold moved from seen_then to seen
        (``hold_change``), where the move is larger than the tracker's own error
        (``hold_deadband_m`` / ``_deg``): a smaller one is the tracker's, not the object's."""
        cfg = self.cfg
        shift, turn = hold_change(seen_then, seen)
        if np.linalg.norm(shift) < cfg.hold_deadband_m and np.degrees(turn.magnitude()) < cfg.hold_deadband_deg:
            return base
        out = base.copy()
        out[:3, :3] = turn.as_matrix() @ base[:3, :3]
        out[:3, 3] = base[:3, 3] + shift
        return out

    def _track(self) -> None:
        obs = self.cell.observe()
        self._next_frame_s += 1.0 / self.cfg.camera_rate_hz
        holding = holds_object(self.motion.opening, obs.gripper_opening_m,
                               min_gap_m=self.cfg.tracking_cfg.hold_min_gap_m)
        res = self._tracker.step(obs, holding=holding)
        hold = None
        if not res.lost:
            self.tracked.append((obs.timestamp_s, res.pose))
            # The object against the hand as this frame shows it (the joints commanded then).
            hold = np.linalg.inv(self.arm.fk(self.motion.q)) @ res.pose @ self._turned
        self._pending.append((self._now + self.cfg.tracker_latency_s, hold))

    def _enter(self, phase: str) -> None:
        now = (self._now, time.perf_counter())
        if self._clock is not None:
            t = self.timings[self.phase]
            t["sim_s"] += now[0] - self._clock[0]
            t["wall_s"] += now[1] - self._clock[1]
        self.phase, self._clock = phase, now

    # -- the run ---------------------------------------------------------------------------------
    def run(self) -> None:
        """One trial's motions, from the first frame to the retreat after release. Raises
        MotionFailure (planning_failed) or a YodoError (perception) where it cannot go on."""
        cfg, m = self.cfg, self.models
        self._enter("perception")
        obs = self.cell.observe()
        self._now = obs.timestamp_s
        self._next_frame_s = self._now + 1.0 / cfg.camera_rate_hz
        self.look = look = self._first_look(obs)
        self._world_T_camera = np.asarray(obs.frame.world_T_camera, np.float64)  # the calibration
        self._intrinsics = obs.frame.intrinsics
        if cfg.tracking:
            self._tracker = CellTracker(cfg.tracking_cfg, background_depth=self.cell.background_depth,
                                        spec=self.spec)
            half = np.asarray(look.start.extents) / 2
            self._tracker.start(obs, look.start.segment.mask, look.start.world_T_box,
                                bounds=(-half, half))
        self.motion = ArmMotion(self.arm, self._command, self.cell.control_period_s,
                                q=np.asarray(obs.arm_qpos, np.float64),
                                opening=self.spec.half_stroke_m, seed=cfg.seed,
                                planner_budget_s=cfg.planner_budget_s)
        self._world = CollisionChecker(self.arm, obstacles_from(look.obstacles), margin_m=0.005)
        # In contact the object touches the receptacle by design; the hand must not: its
        # parts (not their one hull, which fills a tray) and the table, at a finer margin.
        rec = look.world_T_receptacle
        self._contact = CollisionChecker(
            self.arm, [o for o in self._world.obstacles if o.name == "table"]
            + [Obstacle.convex(f"receptacle{i}", part, rec) for i, part in enumerate(m.receptacle_parts)],
            margin_m=cfg.contact_margin_m)
        self._box_mesh = trimesh.creation.box(look.start.extents)
        self._near = self._near_receptacle(look)

        self._enter("grasp")
        subgoals, key_q = self._grasp()
        self._enter("planning")
        self.motion.move_free(self.arm.fk(key_q), self._attached_world(), key_q)
        self._enter("catbc")
        if cfg.tracking:
            self._fresh()
            self._slip()
            if cfg.track_last_inch:
                self._refer(fresh=False)
        self._mark("keypose")
        self._catbc(subgoals)
        self.motion.hold(cfg.arrive_s)
        self._mark("release")
        self.last_inch_s = self._now - self.marks["keypose"]
        self.motion.gripper(self.spec.half_stroke_m, cfg.release_s)
        up = self.arm.fk(self.motion.q)
        up[2, 3] += cfg.retreat_m
        try:
            self.motion.move_line(up, cfg.speed_m_s)
        except MotionFailure:  # let go and open: the verdict says whether the fingers are clear
            pass
        self._enter("done")

    @property
    def _tray(self) -> dict | None:
        """The tray's CAD parameters in the assembly task (grasps clear its walls)."""
        return self.models.receptacle_params if self.task == "battery_assembly" else None

    def _first_look(self, obs: Observation) -> FirstLook:
        """The start estimate, the targets in the world, grasps and planning world (NUNOCS and
        the demo: the paper's method; a baseline brings its own)."""
        cfg, m = self.cfg, self.models
        return first_look(
            obs, self.cell.background_depth, task=self.task, nunocs_model=m.nunocs, demo=m.demo,
            receptacle_mesh=m.receptacle_mesh, receptacle_kind=m.receptacle_kind,
            masker=self.masker, spec=self.spec, tray=self._tray, transfer=cfg.anchor_transfer,
            cfg=cfg.observe, receptacle_params=m.receptacle_params,
            demo_receptacle_params=m.demo_receptacle_params)

    def _near_receptacle(self, look: FirstLook) -> np.ndarray:
        """(K,) whether the object's box at each sub-goal comes within ``near_m`` of the
        receptacle's model at its estimate (there the motion slows to the insertion speed)."""
        m = self.models
        surface, _ = trimesh.sample.sample_surface_even(m.receptacle_mesh, 4000, seed=0)
        points = np.vstack([m.receptacle_mesh.vertices, surface])
        world = points @ look.world_T_receptacle[:3, :3].T + look.world_T_receptacle[:3, 3]
        half = np.asarray(look.start.extents) / 2
        near = []
        for T in look.targets:
            local = np.abs((world - T[:3, 3]) @ T[:3, :3]) - half
            outside = np.linalg.norm(np.maximum(local, 0.0), axis=1)
            near.append(outside.min() < self.cfg.near_m)
        return np.array(near)

    def _mark(self, name: str) -> None:
        self.marks[name] = self._now
        hand = self.arm.fk(self.motion.q)
        self.beliefs[name] = hand @ self._hand_T_box
        if self.cfg.tracking:  # what Ours-no-tracking would have believed here
            self.beliefs[f"{name}_carried"] = hand @ self._carried

    def _attached_world(self) -> CollisionChecker:
        checker = CollisionChecker(self.arm, self._world.obstacles, margin_m=0.005)
        checker.attach(self._box_mesh, self._hand_T_box)
        return checker

    def _grasp(self):
        """Choose and make the grasp; returns (the sub-goals' chosen equivalents, world_T_box
        (K, 4, 4), and the keypose's joints)."""
        cfg, look = self.cfg, self.look
        box = look.start.world_T_box
        goals = self._take(self._choose_grasp(box, look.grasps))
        turned_over = self._look_at_the_ends()
        if cfg.tracking or turned_over:
            # The hold changed: the equivalent chosen for the expected hold may no longer do.
            again = self._goals(self._attached_world(), self.motion.q)
            if again is not None:
                goals = again
            elif turned_over:
                goals = self._grasp_again()
        return goals

    def _choose_grasp(self, box: np.ndarray, grasps):
        """The first grasp (world_T_tcp) of the object at box whose pre-grasp, descent and lift
        are reachable and from whose hold a keypose goal is. Returns (grasp, pre-grasp, its
        IK, hold, goals)."""
        cfg, world = self.cfg, self._world
        beside = CollisionChecker(self.arm, [o for o in world.obstacles if o.name != "table"],
                                  margin_m=world.margin_m)
        for grasp in grasps:
            pre = grasp.copy()
            pre[2, 3] += cfg.pregrasp_height_m
            pre_q = self.motion.ik(pre, self.motion.q, checker=world, restarts=10)
            down = self.motion.ik(grasp, pre_q.q) if pre_q.success else pre_q
            if not (down.success and not beside.in_collision(down.q) and self._liftable(down.q)):
                continue
            hold = np.linalg.inv(grasp) @ box
            self._hand_T_box = hold
            goals = self._goals(self._attached_world(), down.q)
            if goals is not None:
                return grasp, pre, pre_q, hold, goals
        raise MotionFailure("planning_failed", "no grasp with a reachable goal")

    def _take(self, chosen) -> tuple:
        """Make the chosen grasp: pre-grasp, down, close, lift. Returns its goals."""
        cfg = self.cfg
        grasp, pre, pre_q, self._hand_T_box, goals = chosen
        self._carried = self._hand_T_box  # the pre-grasp estimate, carried rigidly by the hand
        self.motion.move_free(pre, self._world, pre_q.q)
        self.motion.move_line(grasp, cfg.speed_m_s)
        if cfg.tracking:
            self._refer()  # the object as the tracker sees it, the fingers still open
        self.motion.gripper(0.0, cfg.grasp_close_s)
        if cfg.tracking:  # closing the fingers moves the object: how, the tracker says
            self._fresh()
            self._reference = None  # from here to the keypose the hold is held rigid, but see _slip
            if cfg.finger_centring:
                self._centre_between_fingers()
            self._lifted = None if self._seen is None else (self._hand_T_box, self._seen)
        self._grasped = self.arm.fk(self.motion.q)
        lift = self._grasped.copy()
        lift[2, 3] += cfg.lift_height_m
        self.motion.move_line(lift, cfg.speed_m_s)
        return goals

    def _grasp_again(self):
        """The cell turned over has no reachable goal from this grasp: set it down where it was
        picked up (turned as the look left it), let go, and grasp it anew, the first look's
        grasps moved with it."""
        cfg = self.cfg
        self.polarity_look["grasped_again"] = True
        put = self._look_turn @ self._grasped  # where it was lifted from, turned as the look left it
        above = put.copy()
        above[2, 3] = self.arm.fk(self.motion.q)[2, 3]
        self.motion.move_line(above, cfg.speed_m_s)
        self.motion.move_line(put, cfg.insert_speed_m_s)
        self.motion.gripper(self.spec.half_stroke_m, cfg.release_s)
        box = put @ self._hand_T_box
        up = put.copy()
        up[2, 3] += cfg.pregrasp_height_m
        self.motion.move_line(up, cfg.speed_m_s)
        goals = self._take(self._choose_grasp(box, [self._look_turn @ g for g in self.look.grasps]))
        if cfg.tracking:
            again = self._goals(self._attached_world(), self.motion.q)
            if again is not None:
                goals = again
        return goals

    def _look_at_the_ends(self) -> bool:
        """The second look at a lifted cell's ends (``polarity_look_deg``); whether it turned the
        hold over. The cell is turned about the vertical through its centre, the smaller way that
        points an end at the camera, where the hand can go straight there and where the arm,
        posed there by the kinematics, would leave ``polarity_look_points`` of the cell's pixels
        in view; else moved higher or nearer the camera, then the other end turned to the
        camera, then each end part of the way (``_look_moves``). NUNOCS sees the new view
        afresh; its axis must agree with the hold's to within ``polarity_look_axis_deg``, else
        the view has no word and the next turn is tried (a hand over an end left NUNOCS 62-73
        degrees off the axis in two assembly trials). Its polarity overrules the first look's
        only where it is surer (the two views as independent evidence: their odds multiply)."""
        cfg = self.cfg
        tcp = self.arm.fk(self.motion.q)
        box = tcp @ self._hand_T_box
        if not self._looks_again(box):
            return False
        centre = box[:3, 3]
        phi = end_to_camera_yaw(box, self._world_T_camera[:3, 3])
        look = self.polarity_look = dict(seen_deg=self._edge_on_deg(box), turns_deg=[], shifts_m=[],
                                         points=[], axes_deg=[], axis_deg=None, upside_down_p=None,
                                         turned_over=False, grasped_again=False)
        opening = float(np.mean(self.look.start.extents[:2]))  # the fingers closed on the cell
        no_word = None  # the turn whose view had no word on the polarity
        for turn_rad, shift in self._look_moves(box, phi):
            if turn_rad == no_word:  # the next turn, not the same view moved a little
                continue
            turn = np.eye(4)
            turn[:3, :3] = Rotation.from_rotvec([0.0, 0.0, turn_rad]).as_matrix()
            turn[:3, 3] = centre - turn[:3, :3] @ centre
            moved = turn.copy()
            moved[:3, 3] += shift
            q_end = self.motion.line_end(self.motion.q, moved @ tcp, cfg.speed_m_s)
            # Where the arm would hide the cell, the hand does not go (the kinematics say so).
            if q_end is None or self.masker.in_view(
                    self._intrinsics, self._world_T_camera, q_end, opening,
                    self._cell_mesh(moved @ box)) < cfg.polarity_look_points:
                continue
            self.motion.move_line(moved @ tcp, cfg.speed_m_s)
            self._look_turn = turn
            self._fresh()
            box_now = self.arm.fk(self.motion.q) @ self._hand_T_box
            pts, camera_T_box = self._near_hold(self.cell.observe(), box_now)
            look["turns_deg"].append(float(np.degrees(turn_rad)))
            look["shifts_m"].append([float(x) for x in shift])
            look["points"].append(int(len(pts)))
            if len(pts) < cfg.polarity_look_points:
                continue
            p = self._upside_down_seen(pts, camera_T_box)
            if p is not None:
                break
            no_word = turn_rad
        else:
            return False
        first = self.look.start.pose.upside_down_p
        if p <= max(first, 1.0 - first):
            return False
        self._turn_over()
        look["turned_over"] = True
        return True

    def _upside_down_seen(self, pts: np.ndarray, camera_T_box: np.ndarray) -> float | None:
        """P(the hold is upside down) as NUNOCS, seeing the held cell afresh in ``pts``, says:
        its confidence in its own up, against the hold's up or with it. None where its axis is
        not the hold's to within ``polarity_look_axis_deg`` (not the same cell's axis: no word)."""
        from yodo.nunocs.infer import NunocsFitError, NunocsInputError, predict

        look = self.polarity_look
        try:
            seen = predict(self.models.nunocs, pts)
        except (NunocsInputError, NunocsFitError):
            return None
        along = float(seen.R[:, 2] @ camera_T_box[:3, 2])
        look["axis_deg"] = float(np.degrees(np.arccos(min(1.0, abs(along)))))
        look["axes_deg"].append(look["axis_deg"])
        if look["axis_deg"] > self.cfg.polarity_look_axis_deg:
            return None
        confidence = max(seen.upside_down_p, 1.0 - seen.upside_down_p)
        p = look["upside_down_p"] = confidence if along < 0 else 1.0 - confidence
        return p

    def _look_moves(self, box: np.ndarray, phi: float):
        """The second look's moves of the lifted cell, in the order tried: (turn about the
        vertical through its centre, shift): an end turned to the camera the smaller way, then
        the other end the other way, each where it is or moved up, nearer the camera, or to
        either side, by ``look_shift_m`` or twice that (the arm between the camera and the cell
        hid all of it, or left 100-175 of its pixels, in two standing trials), then each end
        part of the way (some 35 degrees short of facing the camera), in place."""
        cam = self._world_T_camera[:3, 3] - box[:3, 3]
        towards = np.array([cam[0], cam[1], 0.0]) / max(np.linalg.norm(cam[:2]), 1e-9)
        side, up = np.cross([0.0, 0.0, 1.0], towards), np.array([0.0, 0.0, 1.0])
        d = self.cfg.look_shift_m
        shifts = [np.zeros(3), d * up, d * towards, d * (towards + up), 2 * d * up,
                  1.5 * d * (towards + up), d * (side + up), d * (up - side)]
        other = phi - np.copysign(np.pi, phi)  # the other end, the other way
        for turn in (phi, other):
            for shift in shifts:
                yield turn, shift
        for turn in (0.6 * phi, 0.6 * other):
            yield turn, shifts[0]

    def _cell_mesh(self, world_T_box: np.ndarray) -> trimesh.Trimesh:
        """The cylinder of the first look's box extents at world_T_box (its axis z)."""
        e = np.asarray(self.look.start.extents, np.float64)
        return trimesh.creation.cylinder(radius=float(e[:2].mean()) / 2, height=float(e[2]),
                                         sections=24, transform=world_T_box)

    def _near_hold(self, obs: Observation, world_T_box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(The robot-free frame's points in front of the background within 10 mm of the held
        box, camera frame; camera_T_box): the cell in the hand, for NUNOCS to see afresh."""
        frame = robot_free(obs, self.masker)
        bg = self.cell.background_depth
        front = (frame.depth > 0) & ((bg <= 0) | (frame.depth < bg - 0.003))  # bg 0: no return
        pts, _ = backproject(frame.depth, frame.intrinsics, np.flatnonzero(front.reshape(-1)))
        camera_T_box = invert(np.asarray(frame.world_T_camera, np.float64)) @ world_T_box
        in_box = transform(invert(camera_T_box), pts)
        half = np.asarray(self.look.start.extents) / 2 + 0.01
        return pts[(np.abs(in_box) <= half).all(axis=1)], camera_T_box

    def _edge_on_deg(self, world_T_box: np.ndarray) -> float:
        """The angle between a box's axis and the camera's ray to it (90: its ends edge on)."""
        ray = world_T_box[:3, 3] - self._world_T_camera[:3, 3]
        cos = abs(float(ray @ world_T_box[:3, 2])) / np.linalg.norm(ray)
        return float(np.degrees(np.arccos(min(1.0, cos))))

    def _looks_again(self, world_T_box: np.ndarray) -> bool:
        """Whether the ends of the object, lying at world_T_box, get a second look in the hand."""
        cfg, m = self.cfg, self.models
        if cfg.polarity_look_deg is None or m.nunocs is None or m.nunocs.polarity is None:
            return False
        lying = abs(world_T_box[2, 2]) < 0.5
        return lying and self._edge_on_deg(world_T_box) >= cfg.polarity_look_deg

    def _turn_over(self) -> None:
        """The hold the policy acts on (and the tracker's, from now on) turned over end for end."""
        self._hand_T_box = self._hand_T_box @ HALF_TURN
        self._carried = self._carried @ HALF_TURN
        self._turned = self._turned @ HALF_TURN
        if self._seen is not None:
            self._seen = self._seen @ HALF_TURN
        if self._lifted is not None:
            self._lifted = tuple(h @ HALF_TURN for h in self._lifted)
        self._pending = [(t, None if h is None else h @ HALF_TURN) for t, h in self._pending]

    def _centre_between_fingers(self) -> None:
        """The hold moved along the closing axis (the TCP's y) to midway between the pads."""
        fingers = self.cell.observe().finger_qpos
        if fingers is None:
            return
        hold = self._hand_T_box.copy()
        hold[1, 3] = (fingers[0] - fingers[1]) / 2
        self._hand_T_box = hold

    def _fresh(self) -> None:
        """Hold still until a frame taken from now on has been tracked and is usable."""
        cfg = self.cfg
        self.motion.hold(1.0 / cfg.camera_rate_hz + cfg.tracker_latency_s)

    def _slip(self) -> None:
        """At the keypose, the arm still: the hold tilted by the tracker's change since the
        fingers closed, where that tilt is past ``hold_slip_deg`` and within what a held object
        does (``hold_max_*``). The tracker's change over the transport is less sure than over
        the closing (the arm moved fast), so a smaller change is left out, as the shift alone."""
        cfg = self.cfg
        if self._lifted is None or self._seen is None:
            return
        base, seen_then = self._lifted
        shift, turn = hold_change(seen_then, self._seen)
        tilt = self.slip_deg = float(np.degrees(turn.magnitude()))
        if cfg.hold_slip_deg is None or tilt < cfg.hold_slip_deg:
            return
        if not self._past_held(np.linalg.norm(shift), tilt):
            self._hand_T_box = self._moved_hold(base, seen_then, self._seen)

    def _refer(self, fresh: bool = True) -> None:
        """Take the tracker's hold from a fresh frame as the reference: from now on the hold
        the policy acts on moves as the tracker's does, by its change since the reference.

        The tracker's own in-hand pose is biased: on the gears at 0.5 mm, at the keypose it was
        0.6 mm off across the shaft (median, 14 trials) where the pre-grasp estimate carried by
        the hand was 0.2 mm off. What it gets right is how the object moves against the hand
        over a short while: as the fingers close, and from the keypose through contact."""
        if fresh:
            self._fresh()
        if self._seen is not None:
            self._reference = (self._hand_T_box, self._seen)

    def _liftable(self, q) -> bool:
        lift = self.arm.fk(q)
        lift[2, 3] += self.cfg.lift_height_m
        return self.motion.line_reachable(q, lift, self.cfg.speed_m_s)

    def _tcp(self, world_T_box: np.ndarray) -> np.ndarray:
        return world_T_box @ np.linalg.inv(self._hand_T_box)

    def _goals(self, checker: CollisionChecker, q_from):
        """(sub-goals (K, 4, 4) under the symmetry element chosen, keypose joints) for the hold
        now, or None: of the keypose's symmetric equivalents, nearest the object's orientation
        at joints q_from first, the first whose keypose has collision-free IK with room at the
        joint limits and whose way in (``path_checks`` sub-goals, the last among them) has IK."""
        cfg, targets = self.cfg, self.look.targets
        key = targets[0]
        flip = GOAL_FLIP.get(self.task, False)
        options = symmetric_goals(key, step_deg=cfg.symmetry_step_deg, flip=flip)
        now = self.arm.fk(q_from) @ self._hand_T_box
        checked = np.unique(np.linspace(1, len(targets) - 1, min(cfg.path_checks, len(targets) - 1))
                            .round().astype(int)) if len(targets) > 1 else []
        room = cfg.limit_room_rad

        def feasible(goal):
            sym = np.linalg.inv(key) @ goal  # the symmetry element, in the box frame
            res = self.arm.ik(self._tcp(goal), q_seed=q_from, seed=cfg.seed,
                              config=IKConfig(restarts=4, max_iterations=150),
                              accept=lambda q: not checker.in_collision(q))
            if not res.success or not self.arm.within_limits(res.q, room):
                return None
            q = res.q
            # CatBC takes each sub-goal's equivalent near the object's orientation, not the
            # parse's arbitrary turn about the symmetry axis: so is the way in checked.
            for way in continuous(targets[checked], goal, step_deg=cfg.symmetry_step_deg,
                                  flip=flip):
                step = self.motion.ik(self._tcp(way), q)
                if not step.success or not self.arm.within_limits(step.q, room / 3):
                    return None
                q = step.q
            return sym, res.q

        chosen = choose_goal(options, now, feasible, hand_T_box=self._hand_T_box)
        if chosen is None:
            return None
        sym, key_q = chosen[1]
        return targets @ sym, key_q

    def _catbc(self, goals: np.ndarray) -> None:
        """Alg. 1 from the keypose: each sub-goal in turn, steered to from the hold as last
        seen; a tracked miss past the tolerance is steered out again from the new hold.

        The object's turn about its own axis is its symmetry's: the tracker does not see it
        (it wanders as the hold is re-measured), and the demo's own turn means nothing. So
        each sub-goal is taken as its equivalent (``symmetry_step_deg`` turns) nearest the
        object's orientation now whose hand pose has IK with room at the joint limits."""
        cfg = self.cfg
        room = cfg.limit_room_rad / 3

        def reachable(goal, clear=True):
            res = self.motion.ik(self._tcp(goal), self.motion.q)
            ok = res.success and self.arm.within_limits(res.q, room)
            return res if ok and not (clear and self._contact.in_collision(res.q)) else None

        for k in range(1, len(goals)):
            self.subgoal = k
            speed = cfg.insert_speed_m_s if self._near[k] else cfg.speed_m_s
            options = symmetric_goals(goals[k], step_deg=cfg.symmetry_step_deg)
            for _ in range(cfg.servo_iterations if cfg.tracking else 1):
                now = self.arm.fk(self.motion.q) @ self._hand_T_box
                # The hand clear of the receptacle where it can be, else as near as it goes.
                hold = self._hand_T_box
                chosen = (choose_goal(options, now, reachable, hand_T_box=hold)
                          or choose_goal(options, now, lambda g: reachable(g, clear=False),
                                         hand_T_box=hold))
                if chosen is None:
                    raise MotionFailure("planning_failed", f"no reachable equivalent of sub-goal {k}")
                goal = options[chosen[0]]
                # Where the straight line meets a joint limit, to the solution just checked.
                self.motion.move_line(self._tcp(goal), speed, q_end=chosen[1].q)
                if not cfg.tracking:
                    break
                miss = np.linalg.norm((self.arm.fk(self.motion.q) @ self._hand_T_box)[:3, 3]
                                      - goal[:3, 3])
                if miss < cfg.servo_tolerance_m:
                    break
