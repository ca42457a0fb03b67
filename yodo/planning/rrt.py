"""Asymptotically optimal joint-space planning for the arm (OMPL 2): RRT*, with simplification.

A query plans between two joint configurations of an ``ArmModel``; a state is valid when the
``CollisionChecker`` says it is collision-free (the joint limits are the state space's bounds),
and a motion is valid when every state along the straight joint-space segment, at most
``resolution_rad`` apart, is.

Planners (``PlannerConfig.algorithm``), both from OMPL's RRT* family:
- "rrtstar": RRT* (Karaman & Frazzoli), one tree grown from the start, rewired towards
  shorter paths;
- "aorrtc" (the default): AORRTC, asymptotically optimal RRT-Connect (OMPL 2): two trees, so
  a goal tucked between obstacles (a keypose beside a wall, a wrist at its joint limit) is
  reached as easily as the start is left. On ``yodo bench planner`` (20 queries across a
  wall, 2 shared cores) it solved every query, median 0.2 s and p90 0.4 s, where RRT* with the
  same 3 s budget failed 10-15 % of them and took a median of 0.4 s.

When it stops: both are anytime, so a query ends at the first of
- ``time_budget_s`` elapsed (a hard limit: no solution by then is a failure, not a hang);
- a path no longer than ``cost_factor`` times the straight-line joint distance (a lower bound
  of any path's length, so this says "within x % of optimal at worst");
- ``refine_iterations`` planner iterations after the first solution (refinement has
  diminishing returns; the shortcutting that follows removes most of the remaining detour).
  An iteration is one evaluation of the termination condition: one RRT* extension, or one
  round of AORRTC's search. Ten, not fifty: over the oracle's transfers across the wall (12
  plans) fifty made each plan 2.6 times slower (0.22 s against 0.08 s, four fifths of it
  collision checks) for paths 2.5 % shorter after shortcutting; on ``yodo bench planner`` the
  median path was the same.
The last two are counted, not timed, so a seeded query that stops on them returns the same
path on any machine. If the straight segment itself is free it is returned at once: it is the
optimal path.

Determinism: OMPL draws every planner's, sampler's and simplifier's seed from one global
generator; re-seeding it before each query (``ompl.util.RNG.setSeed``) makes the query depend on
``seed`` only. OMPL logs an error when the generator is re-seeded after first use, which is
exactly what we mean to do, so that message is silenced for the call.

Failures come back as ``PlanResult(success=False, reason=...)``: "start_in_collision",
"goal_in_collision", "start_out_of_limits", "goal_out_of_limits", "no_path_within_budget".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from yodo.errors import YodoError
from yodo.robot.collision import CollisionChecker

START_IN_COLLISION = "start_in_collision"
GOAL_IN_COLLISION = "goal_in_collision"
START_OUT_OF_LIMITS = "start_out_of_limits"
GOAL_OUT_OF_LIMITS = "goal_out_of_limits"
NO_PATH = "no_path_within_budget"
ALGORITHMS = ("rrtstar", "aorrtc")


@dataclass(frozen=True)
class PlannerConfig:
    algorithm: str = "aorrtc"  # or "rrtstar"; see the module doc
    time_budget_s: float = 3.0
    cost_factor: float = 1.25
    refine_iterations: int = 10
    range_rad: float = 0.4  # longest tree extension, joint-space L2 distance
    resolution_rad: float = 0.02  # joint-space L2 step between checked states of a motion
    goal_bias: float = 0.05  # RRT* only
    rewire_factor: float = 1.1  # RRT* only; OMPL's default, scales the k of k-nearest rewiring
    simplify: bool = True
    seed: int = 0

    def __post_init__(self):
        if self.algorithm not in ALGORITHMS:
            raise YodoError(f"PlannerConfig.algorithm must be one of {ALGORITHMS}, "
                            f"got {self.algorithm!r}")
        for name in ("time_budget_s", "range_rad", "resolution_rad", "rewire_factor"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise YodoError(f"PlannerConfig.{name} must be > 0, got {value}")
        if not self.cost_factor >= 1.0:
            raise YodoError(f"PlannerConfig.cost_factor must be >= 1, got {self.cost_factor}")
        if not 0.0 <= self.goal_bias < 1.0:
            raise YodoError(f"PlannerConfig.goal_bias must be in [0, 1), got {self.goal_bias}")
        if self.refine_iterations < 0:
            raise YodoError("PlannerConfig.refine_iterations must be >= 0")


@dataclass(frozen=True)
class PlanResult:
    """A joint-space path (waypoints joined by straight, collision-checked segments) or why not."""

    success: bool
    reason: str  # "" on success, else one of the module's failure reasons
    path: np.ndarray = field(repr=False)  # (K, 7) waypoints, start first, goal last; (0, 7) if none
    plan_s: float  # wall time of the whole query, simplification included
    cost_rad: float  # joint-space length of the returned path (inf when none)
    iterations: int  # planner iterations (0 when the straight segment was free)


def _silenced_seed(seed: int) -> None:
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL treats 0 as "pick one"; keep every seed valid
    finally:
        ou.setLogLevel(level)


def _to_numpy(state, n: int) -> np.ndarray:
    return np.array([state[i] for i in range(n)], np.float64)


def _path_array(path, n: int) -> np.ndarray:
    return np.array([_to_numpy(path.getState(k), n) for k in range(path.getStateCount())])


def plan(checker: CollisionChecker, q_start, q_goal,
         config: PlannerConfig | None = None) -> PlanResult:
    """Plan a collision-free joint-space path from q_start to q_goal (see the module doc)."""
    from ompl import util as ou

    cfg = config or PlannerConfig()
    t0 = time.perf_counter()
    arm = checker.arm
    q_start, q_goal = arm.check_q(q_start), arm.check_q(q_goal)
    n = arm.nq
    lo, hi = arm.joint_limits

    def failed(reason: str, iterations: int = 0) -> PlanResult:
        return PlanResult(False, reason, np.zeros((0, n)), time.perf_counter() - t0, math.inf,
                          iterations)

    for q, limits_reason, collision_reason in ((q_start, START_OUT_OF_LIMITS, START_IN_COLLISION),
                                                (q_goal, GOAL_OUT_OF_LIMITS, GOAL_IN_COLLISION)):
        if np.any(q < lo) or np.any(q > hi):
            return failed(limits_reason)
        if checker.in_collision(q):
            return failed(collision_reason)

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_WARN)  # OMPL's per-query "Info:" lines are noise in a trial's log
    try:
        return _search(checker, q_start, q_goal, cfg, t0, failed)
    finally:
        ou.setLogLevel(level)


def _search(checker: CollisionChecker, q_start: np.ndarray, q_goal: np.ndarray,
            cfg: PlannerConfig, t0: float, failed) -> PlanResult:
    """The OMPL part of ``plan``: start and goal are valid, the log is quiet."""
    from ompl import base as ob, geometric as og

    n = len(q_start)
    lo, hi = checker.arm.joint_limits
    _silenced_seed(cfg.seed)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: not checker.in_collision(_to_numpy(s, n)))
    si.setStateValidityCheckingResolution(cfg.resolution_rad / space.getMaximumExtent())
    si.setup()

    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i], goal[i] = float(q_start[i]), float(q_goal[i])
    straight = float(np.linalg.norm(q_goal - q_start))
    if si.checkMotion(start, goal):
        return PlanResult(True, "", np.stack([q_start, q_goal]), time.perf_counter() - t0,
                          straight, 0)

    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal)
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(cfg.cost_factor * straight))
    pdef.setOptimizationObjective(objective)
    if cfg.algorithm == "rrtstar":
        planner = og.RRTstar(si)
        planner.setGoalBias(cfg.goal_bias)
        planner.setRewireFactor(cfg.rewire_factor)
    else:
        planner = og.AORRTC(si)
    planner.setRange(cfg.range_rad)
    planner.setProblemDefinition(pdef)
    planner.setup()

    deadline = t0 + cfg.time_budget_s
    # The condition reaches the planner through this dict, cleared after the search: a closure
    # over the planner itself would be a cycle through C++ that Python's GC cannot see.
    progress = {"iterations": 0, "first_solution": -1, "planner": planner}

    def should_stop() -> bool:
        progress["iterations"] += 1
        if time.perf_counter() > deadline:
            return True
        if progress["first_solution"] < 0:
            if math.isfinite(progress["planner"].bestCost().value()):
                progress["first_solution"] = progress["iterations"]
            return False
        return progress["iterations"] - progress["first_solution"] >= cfg.refine_iterations

    planner.solve(ob.PlannerTerminationCondition(should_stop))
    del progress["planner"]
    iterations = progress["iterations"]
    if not pdef.hasExactSolution():
        return failed(NO_PATH, iterations)
    path = pdef.getSolutionPath()
    if cfg.simplify:
        _simplify(og.PathSimplifier(si), path)
    return PlanResult(True, "", _path_array(path, n), time.perf_counter() - t0, path.length(),
                      iterations)


def _simplify(simplifier, path) -> None:
    """OMPL's simplify() sequence without its final B-spline smoothing.

    The B-spline turns a handful of waypoints into hundreds; the time parameterisation stops at
    every waypoint to stay on the checked segments, so fewer, longer segments are faster. Each
    step is bounded in iterations, hence deterministic under the seeded RNG.
    """
    for _ in range(5):
        if not simplifier.reduceVertices(path):
            break
    simplifier.collapseCloseVertices(path)
    for _ in range(5):
        if not simplifier.partialShortcutPath(path):
            break
    simplifier.reduceVertices(path)


def path_states(path: np.ndarray, resolution_rad: float) -> np.ndarray:
    """The path's waypoints with straight-line states inserted at most resolution_rad apart.

    These are (a superset of) the states the planner checked along each segment.
    """
    path = np.asarray(path, np.float64)
    if path.ndim != 2 or len(path) == 0:
        raise YodoError(f"path: expected (K, n) waypoints, got shape {path.shape}")
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        steps = max(1, int(math.ceil(np.linalg.norm(b - a) / resolution_rad)))
        out.append(a + np.linspace(0.0, 1.0, steps + 1)[1:, None] * (b - a))
    return np.concatenate(out)
