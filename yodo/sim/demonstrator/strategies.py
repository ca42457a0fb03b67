"""What a demonstrator does in each task: the strategies of the paper's demonstrations, as hand
paths (human) built from the scene's ground truth (a person sees the scene).

- battery standing, ``human_naive``: pinch the lying cell across its middle, turn it upright
  negative end down on the way, set it on the platform, let go;
- battery assembly, ``human_naive``: in tilted, negative end low, press the negative end on the
  spring plate along the tray, lower the positive end in, press the cell onto the floor, let go
  (the spring seats it). A person tilts the cell well clear of the far wall
  (``HUMAN_CELL_TILT_DEG``), not by the least angle its own length allows;
- gear insertion, ``human_naive``: top-down onto the shaft, down to the shaft's base;
- gear insertion, ``human_pivot``: tilted by 15-25 degrees, the bore's lower edge hooked over
  the far side of the shaft top, pivoted level about it while sliding down, then down;
- gear insertion, ``teleop_naive``: the robot does the top-down strategy (the oracle's motion
  utilities, run by ``record.py``).

The insertion waypoints of the naive strategies are the oracle's (``Oracle.insertion_waypoints``):
one definition of where each task's object goes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from yodo.errors import YodoError
from yodo.planning.motion import pose, rot
from yodo.sim.demonstrator.motion import HandPath

MM = 1e-3
STRATEGIES = {
    "gear_insertion": ("human_naive", "human_pivot", "teleop_naive"),
    "battery_standing": ("human_naive",),
    "battery_assembly": ("human_naive",),
}
LIFT_M = 0.06
START_ABOVE_M = 0.12  # the hand waits this far above (and behind) the object, out of contact
RETREAT_M = 0.10
# CatBC keeps the demo's orientation, so the demo's tilt decides which cells clear the far wall:
# at the least tilt for the demo's cell (12 degrees), every test cell stubbier than it ended
# `outside` (docs/trials.md).
HUMAN_CELL_TILT_DEG = 18.0
# How far below the levelled cell's waypoint (0.5 mm above the floor) a person presses it down:
# the grip's give (``HandConfig``) leaves it resting on the floor.
PRESS_DOWN_M = 0.002
PALM_DIRECTION = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2)  # where the palm is, in the grip frame


def check_strategy(task: str, strategy: str) -> None:
    if task not in STRATEGIES:
        raise YodoError(f"unknown task {task!r}; known: {', '.join(STRATEGIES)}")
    if strategy not in STRATEGIES[task]:
        known = {s for v in STRATEGIES.values() for s in v}
        what = "does not fit" if strategy in known else "is no strategy of"
        raise YodoError(f"{strategy!r} {what} {task}; its strategies: "
                        f"{', '.join(STRATEGIES[task])}")


def _frame(x, z) -> np.ndarray:
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    x = x - z * (x @ z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def grip(env) -> tuple[np.ndarray, float, float, float]:
    """(world_T_grip at the object's start, pinch width, depth along x, top above the grip).

    The grip's x points at the camera as far as the object allows (the palm, at -x, then sits
    behind the object and hides less of it), its z up. A cell is pinched across its middle with
    x along its axis: towards its negative end for standing (turned upright, the palm comes up
    over it), else whichever end faces the camera.
    """
    inst = env.episode.instance
    T = env.object_pose
    centre = T[:3, :3] @ np.mean(inst["bounds_m"], axis=0) + T[:3, 3]
    to_camera = env.task.cell.world_T_camera[:3, 3] - centre
    to_camera[2] = 0.0
    up = np.array([0.0, 0.0, 1.0])
    ext = np.asarray(inst["extents_m"])
    if env.category == "gear":
        x, (width, depth, top) = to_camera, (ext[0], ext[1], ext[2] / 2)
    else:
        axis = T[:3, 2]
        if env.task_name == "battery_standing":
            x = -axis
        else:
            x = axis if axis @ to_camera >= 0 else -axis
        width, depth, top = ext[0], ext[2], ext[0] / 2
    world_T_grip = np.eye(4)
    world_T_grip[:3, :3] = _frame(x, up)
    world_T_grip[:3, 3] = centre
    return world_T_grip, float(width), float(depth), float(top)


def _goal_rotation(env, obj_T_grip: np.ndarray) -> np.ndarray:
    """The goal orientation (receptacle frame) among the task's symmetric ones that keeps the
    palm up and behind the object, as seen from the camera (a person making a video keeps the
    object in view), and turns the hand least from where it is."""
    world_T_rec = env.receptacle_pose
    now = env.object_pose[:3, :3] @ obj_T_grip[:3, :3]
    if env.task_name == "battery_assembly":
        lying = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])  # negative end to the spring
        options = [lying @ rot("z", a) for a in np.radians(np.arange(0, 360, 15))]
    else:
        # The oracle's goals also stand a cell on its nub; a person stands it on its negative end.
        options = [rot("z", a) for a in np.radians(np.arange(0, 360, 15))]
    to_camera = env.task.cell.world_T_camera[:3, 3] - world_T_rec[:3, 3]
    to_camera /= np.linalg.norm(to_camera)

    def cost(R):
        g = world_T_rec[:3, :3] @ R @ obj_T_grip[:3, :3]
        palm = g @ PALM_DIRECTION
        turn = Rotation.from_matrix(now.T @ g).magnitude()
        return turn - palm[2] + 2.0 * float(palm @ to_camera)

    return min(options, key=cost)


def _pivot_waypoints(env, R: np.ndarray, rng, d: float) -> list[np.ndarray]:
    """Gear poses in the shaft frame for the anchor-and-pivot: keypose, above the anchor, the
    anchor, the pivot to level while sliding down, then down to the base."""
    p = env.episode.receptacle["params"]
    inst = env.episode.instance
    top = (p["base_height_mm"] + p["shaft_length_mm"]) * MM
    base = p["base_height_mm"] * MM
    r_b = inst["params"]["bore_diameter_mm"] / 2 * MM
    bottom = float(np.asarray(inst["bounds_m"])[0, 2])
    theta = np.radians(rng.uniform(15.0, 25.0))
    far = np.array([1.0, 0.0, 0.0])  # the anchor's side of the shaft, in the shaft frame
    axis = np.cross([0.0, 0.0, 1.0], far)
    margin = 0.5 * MM

    def at(phi: float, lift: float = 0.0) -> np.ndarray:
        tilt = Rotation.from_rotvec(phi * axis).as_matrix()  # the far side down
        Rg = tilt @ R
        local = R.T @ far * r_b + [0.0, 0.0, bottom]  # the bore's lower edge on the far side
        # The near edge of the bore clears the shaft top by the margin until level.
        anchor = np.array([r_b, 0.0, top + margin - 2 * r_b * np.sin(phi) + lift])
        return pose(Rg, anchor - Rg @ local)

    assert (at(theta)[:3, :3] @ (R.T @ far))[2] < 0, "the tilt must lower the far side"
    steps = [at(theta, d), at(theta, 3 * MM), at(theta)]
    steps += [at(phi) for phi in np.linspace(theta, 0.0, 5)[1:]]
    level = at(0.0)
    down = level.copy()
    down[2, 3] += base + 1 * MM - (top + margin)
    return steps + [down]


def human_path(env, strategy: str, rng: np.random.Generator, motion_cfg=None):
    """(HandPath, obj_T_grip, hand geometry (width, depth, top)) of one human demonstration."""
    from yodo.sim.oracle import Oracle

    world_T_grip, width, depth, top = grip(env)
    obj_T_grip = np.linalg.inv(env.object_pose) @ world_T_grip
    start = world_T_grip.copy()
    start[:3, 3] += start[:3, :3] @ [-0.08, 0.0, 0.0] + [0, 0, START_ABOVE_M]
    path = HandPath(start, rng, motion_cfg)
    pre = world_T_grip.copy()
    pre[2, 3] += 0.04
    path.pause(0.5, label="approach")
    path.to(pre, speed="free", label="approach")
    path.hesitate(label="approach")
    path.to(world_T_grip, speed="near", label="approach")
    path.event("grasp")
    path.pause(0.3, label="grasp")
    lift = world_T_grip.copy()
    lift[2, 3] += LIFT_M
    path.to(lift, speed="near", label="grasp")

    oracle = Oracle(env)
    d = oracle.cfg.keypose_distance_m
    R = _goal_rotation(env, obj_T_grip)
    if strategy == "human_pivot":
        waypoints = _pivot_waypoints(env, R, rng, d)
        contact_from = 2
    else:
        waypoints = oracle.insertion_waypoints(R, None, min_tilt_deg=HUMAN_CELL_TILT_DEG)
        contact_from = 2
    if env.task_name == "battery_assembly":
        # A person presses until the spring gives well past half its travel: 2 mm further than
        # the robot's waypoint, for the give of the hand's own grip.
        for wp in waypoints[2:]:
            wp[0, 3] -= 2 * MM
        # And presses the levelled cell onto the floor before letting go: the spring's plate
        # holds up the end it touches, and a cell let go above the floor stays wedged there.
        down = waypoints[-1].copy()
        down[2, 3] -= PRESS_DOWN_M
        waypoints.append(down)
    world_T_rec = env.receptacle_pose
    hand_at = [world_T_rec @ wp @ obj_T_grip for wp in waypoints]
    path.to(hand_at[0], speed="free", label="transport")
    for k, target in enumerate(hand_at[1:], start=1):
        if k == contact_from:
            path.hesitate(label="last_inch")
        path.to(target, speed="near" if k < contact_from else "contact", label="last_inch")
    path.pause(0.3, label="last_inch")
    path.event("release")
    path.pause(0.3, label="release")
    away = path.end
    away[:3, 3] += away[:3, :3] @ [-0.03, 0.0, 0.0] + [0, 0, RETREAT_M]
    path.to(away, speed="free", label="release")
    return path, obj_T_grip, (width, depth, top)
