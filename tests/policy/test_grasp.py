import numpy as np
import pytest

from yodo.policy.grasp import TOOL_DOWN, grasp_poses
from yodo.robot.cell_urdf import GripperSpec


def _box_frame(world_T_obj, bounds):
    """The same object as a policy sees it: NUNOCS's category frame, centred on its box."""
    lo, hi = np.asarray(bounds)
    T = world_T_obj.copy()
    T[:3, 3] = world_T_obj[:3, :3] @ ((lo + hi) / 2) + world_T_obj[:3, 3]
    return T, np.array([(lo - hi) / 2, (hi - lo) / 2])


@pytest.mark.parametrize("task,bounds", [
    ("gear_insertion", [[-0.016, -0.016, 0.0], [0.016, 0.016, 0.01]]),
    ("battery_standing", [[-0.00415, -0.00415, 0.0], [0.00415, 0.00415, 0.0425]]),
    ("battery_assembly", [[-0.00415, -0.00415, 0.0], [0.00415, 0.00415, 0.0425]]),
])
def test_the_oracle_and_a_policy_get_the_same_grasps_of_the_same_object(task, bounds):
    spec = GripperSpec()
    world_T_obj = np.eye(4)
    if task != "gear_insertion":  # a cell lies on its side, its axis along the table
        world_T_obj[:3, :3] = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]) @ np.array(
            [[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    world_T_obj[:3, 3] = (0.5, -0.2, 0.00415 if task != "gear_insertion" else 0.0)
    tray = dict(wall_height_mm=3.5) if task == "battery_assembly" else None
    oracle = grasp_poses(task, world_T_obj, bounds, spec, tray=tray)
    policy = grasp_poses(task, *_box_frame(world_T_obj, bounds), spec, tray=tray)
    assert len(oracle) == {"gear_insertion": 1, "battery_standing": 16, "battery_assembly": 3}[task]
    assert np.allclose(np.stack(oracle), np.stack(policy))


def test_a_gear_is_held_by_its_rim_from_above():
    spec = GripperSpec()
    world_T_gear = np.eye(4)
    world_T_gear[:3, 3] = (0.5, -0.2, 0.0)
    (g,) = grasp_poses("gear_insertion", world_T_gear, [[-0.016, -0.016, 0], [0.016, 0.016, 0.01]],
                       spec)
    assert np.allclose(g[:3, :3], TOOL_DOWN)  # top-down: the bore stays free, along the TCP axis
    assert np.allclose(g[:2, 3], (0.5, -0.2))  # centred: the pads close on the rim
    assert g[2, 3] >= spec.pad_height_m / 2 + 1.5e-3 - 1e-12  # the fingertips clear the table
