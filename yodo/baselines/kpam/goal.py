"""kPAM's action (Manuelli et al. 2019): the object's goal pose by optimisation over SE(3), from
its keypoints, per task.

A task is one YAML under ``conf/kpam/`` (the paper's "manually specifying the task-relevant
keypoints"): costs and constraints on the object's keypoints whose targets are named points,
directions and boxes of the receptacle, computed from its CAD parameters in its own frame
(``POINTS``, ``DIRECTIONS``, ``BOXES``) and carried to the world by its estimated pose. The goal
is the rigid transform T that, applied to the keypoints as observed now, minimises the costs
subject to the constraints: SLSQP over a rotation vector and a translation, from several starts
(the object's axis turned onto the target axis, both ways round and both twists, and a few
seeded random ones), the best feasible one kept.

An axis term names a keypoint and a pair of keypoints: kPAM states the object's axis through
the pair, normalize(p_b - p_a); kPAM 2.0 (Gao & Tedrake 2021) takes the keypoint's predicted
orientation instead (its oriented keypoints).

The YAML's ``approach`` gives the pre-goal, as steps that take the object away from the goal
(an offset in the receptacle frame, or a tilt about one of its keypoints), listed from the goal
outwards: ``GoalResult.waypoints`` runs from the pre-goal back to the goal, one straight move
each.

Policy-side code: it never imports the simulator (tests/test_import_boundary.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import minimize

from yodo.errors import ConfigError, YodoError

MM = 1e-3
LENGTH_SCALE_M = 0.01  # the solver's unit of length: costs are in (distance / 1 cm)^2
ROTATION_REGULARISER = 1e-4  # x (1 - cos angle): of equal goals, the least turn from now
TRANSLATION_REGULARISER = 1e-8  # x (centroid's move / 1 cm)^2: of equal goals, the least move
FEASIBLE_TOLERANCE = 1e-5  # metres for point terms, dot units for axis terms
RANDOM_STARTS = 2
MAX_ITERATIONS = 100
VARIANTS = ("kpam", "kpam2")
UP = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------------------------
# Targets: named points, directions and boxes of a receptacle, in its own frame.


@dataclass(frozen=True)
class Geometry:
    """What the targets are computed from: the receptacle's CAD parameters (its manifest
    ``params``), the object's radius and the task YAML's ``parameters``."""

    params: dict
    radius_m: float
    parameters: dict


def _tray_axis_height(g: Geometry) -> float:
    """A cell lying on the tray's floor has its axis a radius above it."""
    return g.params["floor_thickness_mm"] * MM + g.radius_m


def _spring_point(g: Geometry, length_m: float) -> np.ndarray:
    """The spring's free end at a spring length, at the object's axis height."""
    s = g.params["spring"]
    anchor = np.asarray(s["anchor_m"], np.float64).copy()
    anchor[2] = _tray_axis_height(g)
    return anchor + np.asarray(s["axis"], np.float64) * length_m


def _spring_compressed(g: Geometry) -> np.ndarray:
    s = g.params["spring"]
    return _spring_point(g, s["free_length_m"] * (1.0 - g.parameters["compression_fraction"]))


def _tray_seat(g: Geometry) -> np.ndarray:
    """Where the axis of a cell resting on the tray's floor may run: within the inner end
    walls, a radius in from the side walls, from on the floor to 2 mm above it (the check's
    allowance)."""
    half_l, half_w = _tray_half_inner(g)
    side = max(0.0, half_w - g.radius_m)
    z = _tray_axis_height(g)
    return np.array([[-half_l, -side, z], [half_l, side, z + 2 * MM]])


def _tray_inner(g: Geometry) -> np.ndarray:
    """The space within the tray's four inner walls, from its floor to a diameter above them."""
    half_l, half_w = _tray_half_inner(g)
    floor = g.params["floor_thickness_mm"] * MM
    top = floor + g.params["wall_height_mm"] * MM + 2 * g.radius_m
    return np.array([[-half_l, -half_w, floor], [half_l, half_w, top]])


def _tray_half_inner(g: Geometry) -> tuple[float, float]:
    return g.params["inner_length_mm"] / 2 * MM, g.params["inner_width_mm"] / 2 * MM


def _tray_rim(g: Geometry) -> np.ndarray:
    """The top of the far (+x) inner end wall, on the tray's axis."""
    p = g.params
    return np.array([_tray_half_inner(g)[0], 0.0,
                     (p["floor_thickness_mm"] + p["wall_height_mm"]) * MM])


POINTS = {
    "platform": {
        "platform_top_centre": lambda g: np.array([0.0, 0.0, g.params["height_mm"] * MM]),
    },
    "battery_tray": {
        # The spring's plate when the spring is compressed by the YAML's compression_fraction
        # of its free length: anchor + axis (free length - compression).
        "spring_plate_compressed": _spring_compressed,
        "spring_plate_half": lambda g: _spring_point(g, g.params["spring"]["free_length_m"] / 2),
        "spring_plate_rest": lambda g: _spring_point(g, g.params["spring"]["free_length_m"]),
        "tray_rim": _tray_rim,
    },
    "shaft": {
        "shaft_base_centre": lambda g: np.array([0.0, 0.0, g.params["base_height_mm"] * MM]),
        "shaft_top_centre": lambda g: np.array(
            [0.0, 0.0, (g.params["base_height_mm"] + g.params["shaft_length_mm"]) * MM]),
    },
}
DIRECTIONS = {
    "*": {"up": lambda g: UP, "down": lambda g: -UP},
    "battery_tray": {
        # From the spring's end towards the other: a cell's axis (negative end to nub) runs so.
        "tray_axis": lambda g: np.asarray(g.params["spring"]["axis"], np.float64),
        "towards_spring": lambda g: -np.asarray(g.params["spring"]["axis"], np.float64),
    },
    "shaft": {"shaft_axis": lambda g: UP},
}
BOXES = {"battery_tray": {"tray_seat": _tray_seat, "tray_inner": _tray_inner}}
PARAMETERS = {"compression_fraction": (0.6, lambda v: 0.5 < v < 1.0, "in (0.5, 1)")}


def _names(table: dict, kind: str) -> dict:
    return {**table.get("*", {}), **table.get(kind, {})}


def default_radius_m(kind: str, params: dict) -> float:
    """The object's radius where the policy has no measure of it: for a tray, the radius of the
    cell it was built for (its spring's axis stands that high above the floor). Only the tray's
    targets use it."""
    if kind == "battery_tray":
        return params["spring"]["anchor_m"][2] - params["floor_thickness_mm"] * MM
    return 0.0


# --------------------------------------------------------------------------------------------
# The task spec.


@dataclass(frozen=True)
class Term:
    """One cost or constraint. ``target`` is a point (point_to_point), a direction
    (axis_alignment), a box (point_in_box) or the half-space's point (half_space)."""

    type: str
    keypoint: str
    target: str
    key: str  # where it stands in the YAML, e.g. "constraints[1]"
    pair: tuple[str, str] | None = None  # axis_alignment, kPAM: normalize(p[pair[1]] - p[pair[0]])
    normal: str = ""  # half_space: n . (p - point) >= margin
    weight: float = 1.0  # costs
    tolerance: float = 0.0  # point_to_point: metres; axis_alignment: dot(R a, d) >= 1 - tol
    margin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # point_in_box (per axis), half_space

    def describe(self) -> str:
        return f"{self.key} ({self.type} {self.keypoint} -> {self.target})"


@dataclass(frozen=True)
class ApproachStep:
    """A move away from the goal: an offset (receptacle frame, metres), or a tilt about ``axis``
    (receptacle frame) through the ``pivot`` keypoint by ``deg`` degrees, plus, with ``clear``,
    the least angle that lifts the ``clear`` keypoint's underside (an object radius below it)
    ``margin_m`` above the height of the point ``above``."""

    offset_m: tuple[float, float, float] | None = None
    axis: tuple[float, float, float] | None = None
    pivot: str = ""
    deg: float = 0.0
    clear: str = ""
    above: str = ""
    margin_m: float = 0.0


@dataclass(frozen=True)
class TaskSpec:
    task: str
    receptacle: str  # the receptacle kind whose targets it names
    keypoints: tuple[str, ...]  # the category's, in the order of the detector's rows
    costs: tuple[Term, ...]
    constraints: tuple[Term, ...]
    approach: tuple[ApproachStep, ...]
    parameters: dict = field(default_factory=dict)
    path: str = ""


FIELDS = {
    ("costs", "point_to_point"): {"keypoint", "target", "weight"},
    ("costs", "axis_alignment"): {"keypoint", "pair", "target", "weight"},
    ("constraints", "point_to_point"): {"keypoint", "target", "tolerance_m"},
    ("constraints", "axis_alignment"): {"keypoint", "pair", "target", "tolerance"},
    ("constraints", "point_in_box"): {"keypoint", "box", "margin_m"},
    ("constraints", "half_space"): {"keypoint", "point", "normal", "margin_m"},
}
OPTIONAL = {"weight", "margin_m"}
TARGET_FIELD = {"point_to_point": ("target", POINTS), "axis_alignment": ("target", DIRECTIONS),
                "point_in_box": ("box", BOXES), "half_space": ("point", POINTS)}


class _Reader:
    """Reads a task YAML, each error one line naming the file and the key."""

    def __init__(self, path: str, kind: str, keypoints: tuple[str, ...]):
        self.path, self.kind, self.keypoints = path, kind, keypoints

    def fail(self, key: str, message: str):
        raise ConfigError(f"{self.path}:{key}", message)

    def mapping(self, value, key: str, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(value, dict):
            self.fail(key, f"must be a mapping, got {value!r}")
        for k in value:
            if k not in allowed:
                self.fail(f"{key}.{k}", f"unknown key; known: {', '.join(sorted(allowed))}")
        for k in sorted(required - set(value)):
            self.fail(f"{key}.{k}", "missing")
        return value

    def number(self, value, key: str, *, low: float = 0.0) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= low:
            self.fail(key, f"must be a number >= {low}, got {value!r}")
        return float(value)

    def vector(self, value, key: str) -> tuple[float, float, float]:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * 3
        if not isinstance(value, list) or len(value) != 3:
            self.fail(key, f"must be a number or a list of 3 numbers, got {value!r}")
        return tuple(self.number(v, f"{key}[{i}]", low=-np.inf) for i, v in enumerate(value))

    def keypoint(self, value, key: str) -> str:
        if value not in self.keypoints:
            self.fail(key, f"unknown keypoint {value!r}; known: {', '.join(self.keypoints)}")
        return value

    def target(self, value, key: str, table: dict, what: str) -> str:
        known = _names(table, self.kind)
        if value not in known:
            self.fail(key, f"unknown {what} {value!r} of a {self.kind}; known: "
                           f"{', '.join(sorted(known)) or 'none'}")
        return value

    def term(self, entry, section: str, i: int) -> Term:
        key = f"{section}[{i}]"
        kind = entry.get("type") if isinstance(entry, dict) else None
        types = sorted(t for s, t in FIELDS if s == section)
        if (section, kind) not in FIELDS:
            self.fail(f"{key}.type",
                      f"unknown type {kind!r}; known for {section}: {', '.join(types)}")
        allowed = FIELDS[section, kind]
        e = self.mapping(entry, key, allowed | {"type"}, allowed - OPTIONAL)
        name, table = TARGET_FIELD[kind]
        what = {"point_in_box": "box", "axis_alignment": "direction"}.get(kind, "point")
        args = dict(type=kind, key=key, keypoint=self.keypoint(e["keypoint"], f"{key}.keypoint"),
                    target=self.target(e[name], f"{key}.{name}", table, what))
        if "pair" in e:
            pair = e["pair"]
            if not isinstance(pair, list) or len(pair) != 2 or pair[0] == pair[1]:
                self.fail(f"{key}.pair", f"must be two different keypoints, got {pair!r}")
            args["pair"] = tuple(self.keypoint(p, f"{key}.pair[{j}]") for j, p in enumerate(pair))
        if "normal" in e:
            args["normal"] = self.target(e["normal"], f"{key}.normal", DIRECTIONS, "direction")
        if "weight" in e:
            args["weight"] = self.number(e["weight"], f"{key}.weight")
        for tol in ("tolerance_m", "tolerance"):
            if tol in e:
                args["tolerance"] = self.number(e[tol], f"{key}.{tol}")
        if "margin_m" in e:
            args["margin_m"] = self.vector(e["margin_m"], f"{key}.margin_m")
        return Term(**args)

    def step(self, entry, i: int) -> ApproachStep:
        key = f"approach[{i}]"
        e = self.mapping(entry, key, {"offset_m", "tilt"}, set())
        if len(e) != 1:
            self.fail(key, "must be one of offset_m or tilt")
        if "offset_m" in e:
            return ApproachStep(offset_m=self.vector(e["offset_m"], f"{key}.offset_m"))
        key += ".tilt"
        t = self.mapping(e["tilt"], key, {"axis", "pivot", "deg", "clear"}, {"axis", "pivot"})
        args = dict(axis=self.vector(t["axis"], f"{key}.axis"),
                    pivot=self.keypoint(t["pivot"], f"{key}.pivot"),
                    deg=self.number(t.get("deg", 0.0), f"{key}.deg", low=-90.0))
        if not np.linalg.norm(args["axis"]) > 0:
            self.fail(f"{key}.axis", "must not be zero")
        if "clear" in t:
            c = self.mapping(t["clear"], f"{key}.clear", {"keypoint", "above", "margin_m"},
                             {"keypoint", "above"})
            args.update(clear=self.keypoint(c["keypoint"], f"{key}.clear.keypoint"),
                        above=self.target(c["above"], f"{key}.clear.above", POINTS, "point"),
                        margin_m=self.number(c.get("margin_m", 0.0), f"{key}.clear.margin_m"))
        return ApproachStep(**args)

    def parameters(self, value) -> dict:
        value = self.mapping(value or {}, "parameters", set(PARAMETERS), set())
        out = {}
        for name, (default, ok, rule) in PARAMETERS.items():
            v = value.get(name, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not ok(v):
                self.fail(f"parameters.{name}", f"must be {rule}, got {v!r}")
            out[name] = float(v)
        return out

    def entries(self, value, key: str, *, required: bool = False) -> list:
        if value is None and not required:
            return []
        if not isinstance(value, list) or (required and not value):
            self.fail(key, f"must be a{' non-empty' if required else ''} list, got {value!r}")
        return value


def task_path(task: str) -> Path:
    from yodo.hydra_app import conf_dir

    return conf_dir() / "kpam" / f"{task}.yaml"


def load_task_spec(task: str, category_keypoints: tuple[str, ...], path=None) -> TaskSpec:
    """The task's spec from ``conf/kpam/<task>.yaml`` (or ``path``), checked against the
    category's keypoints and the receptacle's targets: ConfigError naming the file and key."""
    path = Path(path) if path is not None else task_path(task)
    if not path.is_file():
        raise ConfigError("task", f"no kPAM task spec {path} for task {task!r}")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(str(path), f"not valid YAML: {' '.join(str(e).split())}") from e
    category_keypoints = tuple(category_keypoints)
    r = _Reader(str(path), "", category_keypoints)
    doc = r.mapping(doc, "(top)", {"task", "receptacle", "keypoints", "parameters", "costs",
                                   "constraints", "approach"}, {"receptacle", "keypoints", "costs"})
    if doc.get("task", task) != task:
        r.fail("task", f"names task {doc['task']!r}, not {task!r}")
    if doc["receptacle"] not in POINTS:
        r.fail("receptacle",
               f"unknown receptacle {doc['receptacle']!r}; known: {', '.join(POINTS)}")
    named = r.entries(doc["keypoints"], "keypoints", required=True)
    r.kind = doc["receptacle"]
    r.keypoints = tuple(r.keypoint(k, f"keypoints[{i}]") for i, k in enumerate(named))
    costs = tuple(r.term(e, "costs", i) for i, e in enumerate(r.entries(doc["costs"], "costs",
                                                                         required=True)))
    constraints = tuple(r.term(e, "constraints", i)
                        for i, e in enumerate(r.entries(doc.get("constraints"), "constraints")))
    approach = tuple(r.step(e, i) for i, e in enumerate(r.entries(doc.get("approach"), "approach")))
    return TaskSpec(task=task, receptacle=r.kind, keypoints=category_keypoints, costs=costs,
                    constraints=constraints, approach=approach,
                    parameters=r.parameters(doc.get("parameters")), path=str(path))


# --------------------------------------------------------------------------------------------
# The optimisation.


@dataclass
class GoalResult:
    feasible: bool  # every constraint met within FEASIBLE_TOLERANCE
    world_T_goal: np.ndarray  # (4, 4): moves the object from now to the goal (goal keypoints T p)
    pregoal: np.ndarray  # (4, 4): from now to the pre-goal (the approach's steps, then the goal)
    waypoints: tuple  # (4, 4) each, pre-goal ... goal: the approach undone a step at a time
    cost: float  # the costs at the goal, distances in LENGTH_SCALE_M (no regulariser)
    violation: float  # the largest: metres (point terms) or dot units (axis terms)
    message: str  # "" when feasible; else which constraint, and by how much
    points_goal: np.ndarray | None = None  # (K, 3) the keypoints at the goal, world frame


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula."""
    theta = float(np.sqrt(rotvec @ rotvec))
    k = _skew(rotvec)
    if theta < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + np.sin(theta) / theta * k + (1.0 - np.cos(theta)) / theta**2 * k @ k


def axis_angle(axis, angle: float) -> np.ndarray:
    u = np.asarray(axis, np.float64)
    return rotation(u / np.linalg.norm(u) * angle)


def align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The least rotation taking unit direction a onto unit direction b."""
    cross, dot = np.cross(a, b), float(a @ b)
    s = float(np.linalg.norm(cross))
    if s < 1e-9:
        if dot > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return axis_angle(perp, np.pi)
    return axis_angle(cross, np.arctan2(s, dot))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _left_jacobian(r: np.ndarray) -> np.ndarray:
    """J with exp(r + d) = exp(J d) exp(r) to first order."""
    theta = float(np.sqrt(r @ r))
    k = _skew(r)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * k + k @ k / 6.0
    return (np.eye(3) + (1.0 - np.cos(theta)) / theta**2 * k
            + (theta - np.sin(theta)) / theta**3 * k @ k)


class _Pose:
    """The object at x = (rotation vector r, translation tau / LENGTH_SCALE_M) about a start
    rotation R0: R = exp(r) R0, q = R (p - c) + c + tau, c the keypoints' centroid; with the
    derivatives of R v (for any v, ``turn``) and of q (``dq``: (K, 3, 6)) with respect to x."""

    def __init__(self, x: np.ndarray, R0: np.ndarray, p: np.ndarray, c: np.ndarray):
        self.R = rotation(x[:3]) @ R0
        self.J = _left_jacobian(x[:3])
        v = (p - c) @ self.R.T
        self.q = v + c + x[3:] * LENGTH_SCALE_M
        self.dq = np.zeros((len(p), 3, 6))
        self.dq[:, :, :3] = -np.einsum("kij,jl->kil", np.array([_skew(u) for u in v]), self.J)
        self.dq[:, :, 3:] = np.eye(3) * LENGTH_SCALE_M

    def turn(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R a and its derivative (3, 6)."""
        ra = self.R @ a
        return ra, np.hstack([-_skew(ra) @ self.J, np.zeros((3, 3))])


class _Problem:
    """The spec's terms compiled in the receptacle frame (where every target is): the
    objective, the constraints as rows g(x) >= 0 in solver units, both with their exact
    gradients, and the constraints' violations in metres or dot units."""

    def __init__(self, spec: TaskSpec, points: np.ndarray, axes: np.ndarray | None, variant: str,
                 g: Geometry):
        idx = {k: i for i, k in enumerate(spec.keypoints)}
        self.p, self.c = points, points.mean(axis=0)
        kind = spec.receptacle

        def point(n):
            return _names(POINTS, kind)[n](g)

        def direction(n):
            return _unit(_names(DIRECTIONS, kind)[n](g))

        def axis(t: Term) -> np.ndarray:
            if variant == "kpam2":
                return _unit(axes[idx[t.keypoint]])
            a, b = t.pair
            return _unit(points[idx[b]] - points[idx[a]])

        self.point_costs = [(idx[t.keypoint], point(t.target), t.weight)
                            for t in spec.costs if t.type == "point_to_point"]
        self.axis_costs = [(axis(t), direction(t.target), t.weight)
                           for t in spec.costs if t.type == "axis_alignment"]
        self.constraints = []
        for t in spec.constraints:
            i = idx[t.keypoint]
            if t.type == "point_to_point":
                self.constraints.append((t, i, point(t.target), t.tolerance))
            elif t.type == "axis_alignment":
                self.constraints.append((t, axis(t), direction(t.target), t.tolerance))
            elif t.type == "point_in_box":
                lo, hi = _names(BOXES, kind)[t.target](g)
                m = np.asarray(t.margin_m)
                lo, hi = lo + m, hi - m
                mid = (lo + hi) / 2
                lo, hi = np.minimum(lo, mid), np.maximum(hi, mid)  # a box thinner than its margins
                self.constraints.append((t, i, lo, hi))
            else:
                self.constraints.append((t, i, point(t.target), direction(t.normal), t.margin_m[0]))
        axis_terms = [(a, d) for a, d, _ in self.axis_costs] + \
            [(c[1], c[2]) for c in self.constraints if c[0].type == "axis_alignment"]
        self.first_axis = axis_terms[0] if axis_terms else None

    def start_groups(self, rng: np.random.Generator) -> list[list[np.ndarray]]:
        """Start rotations, in the order tried: the first axis term's axis turned onto its
        target (its two twists about it), then onto its opposite, then seeded random ones."""
        groups = []
        if self.first_axis is not None:
            a, d = self.first_axis
            for sign in (1.0, -1.0):
                base = align(a, sign * d)
                groups.append([base, axis_angle(d, np.pi) @ base])
        else:
            groups.append([np.eye(3)])
        turns = rng.normal(size=(RANDOM_STARTS, 3)) * np.pi / np.sqrt(3)
        groups.append([rotation(v) for v in turns])
        return groups

    def pose(self, x: np.ndarray, R0: np.ndarray) -> _Pose:
        return _Pose(x, R0, self.p, self.c)

    def cost(self, s: _Pose, with_gradient: bool = False):
        """The costs, distances in LENGTH_SCALE_M (and their gradient)."""
        f, grad = 0.0, np.zeros(6)
        for i, t, w in self.point_costs:
            d = (s.q[i] - t) / LENGTH_SCALE_M
            f += w * float(d @ d)
            grad += 2.0 * w / LENGTH_SCALE_M * d @ s.dq[i]
        for a, t, w in self.axis_costs:
            ra, dra = s.turn(a)
            f += w * (1.0 - float(ra @ t))
            grad -= w * t @ dra
        return (f, grad) if with_gradient else f

    def objective(self, x: np.ndarray, R0: np.ndarray) -> tuple[float, np.ndarray]:
        """The costs plus the regularisers, and the gradient."""
        s = self.pose(x, R0)
        f, grad = self.cost(s, with_gradient=True)
        R = s.R
        f += (ROTATION_REGULARISER * (3.0 - np.trace(R)) / 2
              + TRANSLATION_REGULARISER * float(x[3:] @ x[3:]))
        vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        grad[:3] += ROTATION_REGULARISER / 2 * vee @ s.J
        grad[3:] += 2.0 * TRANSLATION_REGULARISER * x[3:]
        return f, grad

    def _rows(self, x: np.ndarray, R0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.pose(x, R0)
        rows, jac = [], []
        for c in self.constraints:
            t = c[0]
            if t.type == "point_to_point":
                d = (s.q[c[1]] - c[2]) / LENGTH_SCALE_M
                rows.append([(c[3] / LENGTH_SCALE_M) ** 2 - d @ d])
                jac.append(-2.0 / LENGTH_SCALE_M * d @ s.dq[c[1]])
            elif t.type == "axis_alignment":
                ra, dra = s.turn(c[1])
                rows.append([float(ra @ c[2]) - (1.0 - c[3])])
                jac.append(c[2] @ dra)
            elif t.type == "point_in_box":
                q, dq = s.q[c[1]] / LENGTH_SCALE_M, s.dq[c[1]] / LENGTH_SCALE_M
                rows += [q - c[2] / LENGTH_SCALE_M, c[3] / LENGTH_SCALE_M - q]
                jac += [dq, -dq]
            else:
                rows.append([(float(c[3] @ (s.q[c[1]] - c[2])) - c[4]) / LENGTH_SCALE_M])
                jac.append(c[3] @ s.dq[c[1]] / LENGTH_SCALE_M)
        return np.concatenate(rows), np.vstack(jac).reshape(-1, 6)

    def rows(self, x: np.ndarray, R0: np.ndarray) -> np.ndarray:
        return self._rows(x, R0)[0]

    def rows_jacobian(self, x: np.ndarray, R0: np.ndarray) -> np.ndarray:
        return self._rows(x, R0)[1]

    def violations(self, s: _Pose) -> list[tuple[float, Term, str]]:
        """(violation, term, in words) per constraint, in metres or dot units."""
        out = []
        for c in self.constraints:
            t, q = c[0], s.q
            if t.type == "point_to_point":
                v = max(0.0, float(np.linalg.norm(q[c[1]] - c[2])) - c[3])
            elif t.type == "axis_alignment":
                v = max(0.0, (1.0 - c[3]) - float((s.R @ c[1]) @ c[2]))
            elif t.type == "point_in_box":
                v = max(0.0, float(np.max(np.r_[c[2] - q[c[1]], q[c[1]] - c[3]])))
            else:
                v = max(0.0, c[4] - float(c[3] @ (q[c[1]] - c[2])))
            words = f"{v:.4f} in dot" if t.type == "axis_alignment" else f"{v / MM:.2f} mm"
            out.append((v, t, words))
        return out

    def initial(self, R0: np.ndarray) -> np.ndarray:
        """The start's translation: the first point cost's keypoint on its target."""
        x = np.zeros(6)
        if self.point_costs:
            i, t, _ = self.point_costs[0]
            x[3:] = (t - self.pose(x, R0).q[i]) / LENGTH_SCALE_M
        return x


def _transform(R: np.ndarray, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _tilt_angle(step: ApproachStep, S: np.ndarray, points: np.ndarray, idx: dict, kind: str,
                g: Geometry) -> float:
    """The step's angle (radians): its degrees, plus the least that clears its ``clear``
    keypoint above its ``above`` point (searched in 0.1 degree steps up to 90)."""
    angle = np.radians(step.deg)
    if not step.clear:
        return angle
    pivot, kp = (S[:3, :3] @ points[idx[n]] + S[:3, 3] for n in (step.pivot, step.clear))
    need = _names(POINTS, kind)[step.above](g)[2] + step.margin_m + g.radius_m
    # The keypoint's height as it turns about the axis through the pivot (Rodrigues).
    u, v = _unit(step.axis), kp - pivot
    along = (u @ v) * u
    grid = np.radians(np.arange(0.0, 90.05, 0.1))
    z = pivot[2] + along[2] + np.cos(grid) * (v - along)[2] + np.sin(grid) * np.cross(u, v)[2]
    ok = np.flatnonzero(z >= need)
    return angle + float(grid[ok[0]] if len(ok) else grid[int(np.argmax(z))])


def _approach(spec: TaskSpec, S: np.ndarray, points: np.ndarray, g: Geometry) -> list[np.ndarray]:
    """Receptacle-frame transforms (from now), pre-goal first, goal last."""
    idx = {k: i for i, k in enumerate(spec.keypoints)}
    stages = [S]
    for step in spec.approach:
        S = stages[-1]
        if step.offset_m is not None:
            M = _transform(np.eye(3), step.offset_m)
        else:
            P = S[:3, :3] @ points[idx[step.pivot]] + S[:3, 3]
            R = axis_angle(step.axis, _tilt_angle(step, S, points, idx, spec.receptacle, g))
            M = _transform(R, P - R @ P)
        stages.append(M @ S)
    return stages[::-1]


def solve_goal(spec: TaskSpec, points_world, axes_world=None, *, variant: str,
               world_T_receptacle, receptacle_kind: str, receptacle_params: dict,
               object_radius_m: float | None = None, seed: int = 0) -> GoalResult:
    """The goal of the object whose keypoints (spec.keypoints order) are ``points_world`` (K, 3)
    now, with their predicted unit orientations ``axes_world`` (K, 3) for kPAM 2.0 (None for
    kPAM). ``object_radius_m``: the object's radius as the policy measures it (its point
    cloud), for the targets that need it (a cell lying in its tray); by default the radius of
    the cell the receptacle was made for (``default_radius_m``). Infeasible is a result
    (``feasible`` False, ``message`` says why), never an exception. Deterministic."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if receptacle_kind != spec.receptacle:
        raise YodoError(f"{spec.path}: the task's targets are a {spec.receptacle}'s, "
                        f"not a {receptacle_kind}'s")
    W = np.asarray(world_T_receptacle, np.float64)
    Wi = np.linalg.inv(W)
    k = len(spec.keypoints)
    pts = np.asarray(points_world, np.float64).reshape(k, 3) @ Wi[:3, :3].T + Wi[:3, 3]
    axes = None
    if variant == "kpam2":
        if axes_world is None:
            raise ValueError("kPAM 2.0 needs the keypoints' predicted orientations (axes_world)")
        axes = np.asarray(axes_world, np.float64).reshape(k, 3) @ Wi[:3, :3].T
    radius = default_radius_m(receptacle_kind, receptacle_params) if object_radius_m is None \
        else float(object_radius_m)
    g = Geometry(receptacle_params, radius, spec.parameters)
    identity = np.eye(4)
    if not (np.isfinite(pts).all() and (axes is None or np.isfinite(axes).all())):
        return GoalResult(False, identity, identity, (identity, identity), np.inf, np.inf,
                          "the keypoints are not finite")
    problem = _Problem(spec, pts, axes, variant, g)
    best, tried = None, 0
    # A group of starts is tried only where the ones before found nothing feasible.
    for group in problem.start_groups(np.random.default_rng(seed)):
        for R0 in group:
            constraints = [{"type": "ineq", "fun": problem.rows, "jac": problem.rows_jacobian,
                            "args": (R0,)}] if problem.constraints else []
            res = minimize(problem.objective, problem.initial(R0), args=(R0,), jac=True,
                           method="SLSQP", constraints=constraints,
                           options=dict(maxiter=MAX_ITERATIONS, ftol=1e-10))
            tried += 1
            worst = max(problem.violations(problem.pose(res.x, R0)), key=lambda v: v[0],
                        default=(0.0, None, ""))
            ok = worst[0] <= FEASIBLE_TOLERANCE
            # Feasible before not; then the lower objective, or the smaller violation.
            key = (not ok, float(res.fun) if ok else worst[0])
            if best is None or key < best[0]:
                best = (key, R0, res, worst)
        if not best[0][0]:
            break
    _, R0, res, worst = best
    s = problem.pose(res.x, R0)
    R, q = s.R, s.q
    S = _transform(R, problem.c + res.x[3:] * LENGTH_SCALE_M - R @ problem.c)
    world = [W @ T @ Wi for T in _approach(spec, S, pts, g)]
    feasible = worst[0] <= FEASIBLE_TOLERANCE
    message = "" if feasible else (
        f"{spec.path}: {worst[1].describe()} violated by {worst[2]} at the best of {tried} "
        f"starts (SLSQP: {res.message})")
    return GoalResult(feasible=feasible, world_T_goal=world[-1], pregoal=world[0],
                      waypoints=tuple(world), cost=problem.cost(s), violation=float(worst[0]),
                      message=message, points_goal=q @ W[:3, :3].T + W[:3, 3])
