"""kPAM's goal by optimisation: the goal of an object's TRUE keypoints passes each task's success
check on the hand-placed state; bad specs are one-line config errors; an impossible one is an
infeasible result; kPAM 2.0 aligns its predicted orientations, kPAM its keypoint pairs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from yodo.baselines import keypoints
from yodo.baselines.kpam.goal import GoalResult, align, axis_angle, load_task_spec, solve_goal
from yodo.errors import ConfigError
from yodo.sim.tasks.base import yaw_pose
from yodo.sim.tasks.battery_assembly import MIN_COMPRESSION_M, battery_assembly_verdict
from yodo.sim.tasks.battery_standing import battery_standing_verdict, on_its_side
from yodo.sim.tasks.checks import axis_angle_deg
from yodo.sim.tasks.gear_insertion import gear_verdict

VARIANTS = ("kpam", "kpam2")
TASKS = {"battery_standing": ("battery", "platform"),
         "battery_assembly": ("battery", "battery_tray"),
         "gear_insertion": ("gear", "shaft")}


def _pair(built_assets, task: str, name: str):
    category, kind = TASKS[task]
    manifest = built_assets[category][1]
    inst = next(i for i in manifest["instances"] if i["name"] == name)
    rec = next(r for r in manifest["receptacles"]
               if r["kind"] == kind and r["for_instance"] == name)
    return inst, rec


def _solve(task: str, inst: dict, rec: dict, world_T_obj, world_T_rec, variant: str,
           **kw) -> tuple[GoalResult, np.ndarray]:
    """The goal of the instance's true keypoints, and the instance's pose at it in the
    receptacle frame."""
    category, kind = TASKS[task]
    spec = load_task_spec(task, keypoints.names(category))
    points, axes = keypoints.ordered(inst, world_T_obj)
    res = solve_goal(spec, points, axes if variant == "kpam2" else None, variant=variant,
                     world_T_receptacle=world_T_rec, receptacle_kind=kind,
                     receptacle_params=rec["params"], **kw)
    return res, np.linalg.inv(world_T_rec) @ res.world_T_goal @ world_T_obj


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", ["cell_aaaa", "battery4", "battery9"])
def test_a_cell_on_its_side_stands_on_its_platform(built_assets, name, variant):
    inst, platform = _pair(built_assets, "battery_standing", name)
    start = on_its_side(inst, (0.42, 0.12), 0.7)
    res, rec_T_obj = _solve("battery_standing", inst, platform, start,
                            yaw_pose(0.55, -0.15, 0.0, 2.0), variant)
    assert res.feasible, res.message
    assert res.message == "" and res.violation <= 1e-5 and res.cost < 1e-6
    assert battery_standing_verdict(rec_T_obj, inst, platform) == (True, "")
    # The pre-goal: the goal 4 cm up (the receptacle's +z is the world's); the waypoints end there.
    np.testing.assert_allclose(res.pregoal[:3, 3] - res.world_T_goal[:3, 3], [0, 0, 0.04],
                               atol=1e-9)
    np.testing.assert_allclose(res.waypoints[-1], res.world_T_goal)
    now = keypoints.ordered(inst, start)[0]
    np.testing.assert_allclose(res.points_goal, now @ res.world_T_goal[:3, :3].T
                               + res.world_T_goal[:3, 3], atol=1e-12)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name, turned", [("gear_train01", False), ("gear1", True),
                                          ("gear2", False), ("gear5", True)])
def test_a_gear_goes_down_its_shaft(built_assets, name, turned, variant):
    """Lying on the table, face up or turned over and tilted (a flip-symmetric gear's keypoints
    are labelled by where it lies, a hub gear's follow the part)."""
    inst, shaft = _pair(built_assets, "gear_insertion", name)
    start = yaw_pose(0.4, 0.1, 0.02, 0.3)
    if turned:
        start[:3, :3] = start[:3, :3] @ axis_angle([1.0, 0.2, 0.0], np.pi - 0.2)
    res, rec_T_obj = _solve("gear_insertion", inst, shaft, start, yaw_pose(0.55, -0.1, 0.0, 1.0),
                            variant)
    assert res.feasible, res.message
    assert gear_verdict(rec_T_obj, inst, shaft) == (True, "")
    bottom = keypoints.ordered(inst, rec_T_obj)[0][0]
    np.testing.assert_allclose(bottom, [0, 0, shaft["params"]["base_height_mm"] * 1e-3], atol=1e-6)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", ["cell_aaaa", "battery3", "battery9"])
def test_a_cell_lies_in_its_tray_pressing_the_spring(built_assets, name, variant):
    inst, tray = _pair(built_assets, "battery_assembly", name)
    start, world_T_tray = on_its_side(inst, (0.42, 0.12), -0.4), yaw_pose(0.5, -0.15, 0.0, 2.5)
    res, rec_T_obj = _solve("battery_assembly", inst, tray, start, world_T_tray, variant)
    assert res.feasible, res.message
    s = tray["params"]["spring"]
    negative_end = rec_T_obj[:3, 3]  # the cell's origin is its flat end's centre
    compression = s["free_length_m"] - (negative_end[0] - s["anchor_m"][0])
    assert compression > max(MIN_COMPRESSION_M, s["free_length_m"] / 2)
    np.testing.assert_allclose(compression, 0.6 * s["free_length_m"], atol=1e-6)
    spring = dict(compression_m=compression, lateral_m=0.0, tilt_deg=0.0)
    assert battery_assembly_verdict(rec_T_obj, inst, tray, spring) == (True, "")
    assert rec_T_obj[0, 2] > 0.999  # along +x, away from the spring
    # The way in: tilted up at the nub end, ahead of the spring, 4 cm up; then down, pushed in
    # 18 mm, levelled.
    steps = [np.linalg.inv(world_T_tray) @ T @ start for T in res.waypoints]
    assert len(steps) == 4
    tilt = axis_angle_deg(steps[0][:3, 2], [1, 0, 0])
    assert 5 < tilt < 30 and steps[0][2, 2] > 0
    np.testing.assert_allclose(steps[0][:3, 3] - steps[1][:3, 3], [0, 0, 0.04], atol=1e-9)
    np.testing.assert_allclose(steps[1][:3, 3] - steps[2][:3, 3], [0.018, 0, 0], atol=1e-9)
    assert steps[1][0, 3] - s["anchor_m"][0] > s["free_length_m"]  # ahead of the free spring
    np.testing.assert_allclose(steps[2][:3, 3], negative_end, atol=1e-9)


def test_the_measured_radius_sets_the_cells_height_in_the_tray(built_assets):
    inst, tray = _pair(built_assets, "battery_assembly", "battery3")
    args = ("battery_assembly", inst, tray, on_its_side(inst, (0.42, 0.12), 0.0),
            yaw_pose(0.5, -0.15, 0.0, 0.0), "kpam")
    _, default = _solve(*args)
    res, measured = _solve(*args, object_radius_m=inst["extents_m"][0] / 2 + 0.001)
    assert res.feasible, res.message
    np.testing.assert_allclose(measured[2, 3] - default[2, 3], 0.001, atol=1e-7)


def test_the_goal_is_deterministic_and_fast(built_assets):
    import time

    inst, platform = _pair(built_assets, "battery_standing", "battery2")
    args = ("battery_standing", inst, platform, on_its_side(inst, (0.4, 0.1), 1.0),
            yaw_pose(0.6, -0.1, 0.0, -0.5), "kpam")
    t0 = time.perf_counter()
    a, _ = _solve(*args)
    elapsed = time.perf_counter() - t0
    b, _ = _solve(*args)
    np.testing.assert_array_equal(a.world_T_goal, b.world_T_goal)
    assert elapsed < 0.5  # typically ~5 ms; loose for a loaded machine


def _write(tmp_path, text: str):
    p = tmp_path / "task.yaml"
    p.write_text(text)
    return p


SPEC = """
task: battery_standing
receptacle: platform
keypoints: [negative_end, positive_end]
costs:
  - {{type: point_to_point, keypoint: {kp}, target: {target}, weight: 1.0}}
constraints:
{constraints}
"""


@pytest.mark.parametrize("kp, target, key, words", [
    ("nub", "platform_top_centre", "costs[0].keypoint", "unknown keypoint 'nub'"),
    ("negative_end", "tray_rim", "costs[0].target", "unknown point 'tray_rim' of a platform"),
])
def test_an_unknown_keypoint_or_target_is_a_config_error(tmp_path, kp, target, key, words):
    path = _write(tmp_path, SPEC.format(kp=kp, target=target, constraints="  []"))
    with pytest.raises(ConfigError) as e:
        load_task_spec("battery_standing", keypoints.names("battery"), path)
    msg = str(e.value)
    assert "\n" not in msg and f"{path}:{key}" in msg and words in msg


def test_an_unknown_field_is_a_config_error(tmp_path):
    path = _write(tmp_path, SPEC.format(kp="negative_end", target="platform_top_centre",
                                        constraints="  - {type: point_to_point, keypoint: "
                                                    "negative_end, target: up, tol: 1}"))
    with pytest.raises(ConfigError, match=r"constraints\[0\]\.tol: unknown key"):
        load_task_spec("battery_standing", keypoints.names("battery"), path)


def test_an_impossible_spec_is_an_infeasible_result(tmp_path, built_assets):
    """One keypoint held exactly at two points 15 mm apart."""
    inst, platform = _pair(built_assets, "battery_standing", "battery1")
    text = SPEC.format(kp="negative_end", target="platform_top_centre", constraints="""
  - {type: point_to_point, keypoint: negative_end, target: platform_top_centre, tolerance_m: 0.0}
""")
    spec = load_task_spec("battery_standing", keypoints.names("battery"), _write(tmp_path, text))
    far = replace(spec.constraints[0], key="constraints[1]", keypoint="positive_end")
    spec = replace(spec, constraints=spec.constraints + (far,))
    points, _ = keypoints.ordered(inst, on_its_side(inst, (0.4, 0.1), 0.0))
    res = solve_goal(spec, points, None, variant="kpam", world_T_receptacle=np.eye(4),
                     receptacle_kind="platform", receptacle_params=platform["params"])
    assert not res.feasible
    assert res.violation > 0.01  # half the cell's length at least
    assert "violated by" in res.message and "point_to_point" in res.message
    assert res.world_T_goal.shape == (4, 4) and np.isfinite(res.world_T_goal).all()


def test_keypoints_that_are_not_finite_are_an_infeasible_result(built_assets):
    inst, platform = _pair(built_assets, "battery_standing", "battery1")
    spec = load_task_spec("battery_standing", keypoints.names("battery"))
    res = solve_goal(spec, np.full((2, 3), np.nan), None, variant="kpam",
                     world_T_receptacle=np.eye(4), receptacle_kind="platform",
                     receptacle_params=platform["params"])
    assert not res.feasible and "not finite" in res.message


def test_kpam2_aligns_its_predicted_axes_kpam_its_keypoint_pair(built_assets):
    inst, platform = _pair(built_assets, "battery_standing", "battery5")
    start = on_its_side(inst, (0.4, 0.1), 0.3)
    points, axes = keypoints.ordered(inst, start)
    # Predicted orientations 6 degrees off the line through the two keypoints.
    off = axis_angle(np.cross(axes[0], [0, 0, 1.0]), np.radians(6.0))
    noisy = axes @ off.T
    pair = (points[1] - points[0]) / np.linalg.norm(points[1] - points[0])
    spec = load_task_spec("battery_standing", keypoints.names("battery"))
    up = []
    for variant in VARIANTS:
        res = solve_goal(spec, points, noisy if variant == "kpam2" else None, variant=variant,
                         world_T_receptacle=np.eye(4), receptacle_kind="platform",
                         receptacle_params=platform["params"])
        assert res.feasible, res.message
        R = res.world_T_goal[:3, :3]
        up.append((axis_angle_deg(R @ noisy[0], [0, 0, 1]), axis_angle_deg(R @ pair, [0, 0, 1])))
    (k1_pred, k1_pair), (k2_pred, k2_pair) = up
    assert k1_pair < 0.05 and abs(k1_pred - 6.0) < 0.05  # kPAM: the pair upright
    assert k2_pred < 0.05 and abs(k2_pair - 6.0) < 0.05  # kPAM 2.0: its prediction upright


def test_align_turns_one_direction_onto_another():
    rng = np.random.default_rng(0)
    for a, b in [rng.normal(size=(2, 3)), ([0, 0, 1.0], [0, 0, -1.0])]:
        a, b = np.asarray(a) / np.linalg.norm(a), np.asarray(b) / np.linalg.norm(b)
        R = align(a, b)
        np.testing.assert_allclose(R @ a, b, atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
