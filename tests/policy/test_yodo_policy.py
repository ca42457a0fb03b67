"""The YODO policy's own bookkeeping of the hold, apart from the cell."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from yodo.policy.yodo_policy import Cell, Models, YodoPolicy, YodoPolicyConfig


def _policy(finger_qpos, **cfg) -> YodoPolicy:
    obs = SimpleNamespace(finger_qpos=None if finger_qpos is None else np.asarray(finger_qpos))
    cell = Cell(observe=lambda: obs, command=lambda q, opening: None, control_period_s=0.004,
                background_depth=np.zeros((2, 2), np.float32))
    demo = SimpleNamespace(meta=dict(task="gear_insertion"))
    models = Models(nunocs=None, demo=demo, receptacle_mesh=None, receptacle_kind="shaft",
                    receptacle_params={})
    return YodoPolicy(cell, models, "gear_insertion", YodoPolicyConfig(**cfg))


def test_the_hold_is_centred_between_the_closed_fingers():
    policy = _policy([0.0213, 0.0209])
    hold = np.eye(4)
    hold[:3, 3] = [0.0004, -0.0003, 0.002]  # the pre-grasp estimate against the hand
    policy._hand_T_box = hold.copy()
    policy._centre_between_fingers()
    # Along the closing axis (the TCP's y) midway between the pads; elsewhere as it was.
    np.testing.assert_allclose(policy._hand_T_box[:3, 3], [0.0004, 0.0002, 0.002], atol=1e-12)
    np.testing.assert_array_equal(policy._hand_T_box[:3, :3], hold[:3, :3])


def test_without_the_fingers_joint_states_the_hold_stays():
    policy = _policy(None)
    hold = np.eye(4)
    hold[1, 3] = -0.0003
    policy._hand_T_box = hold.copy()
    policy._centre_between_fingers()
    np.testing.assert_array_equal(policy._hand_T_box, hold)


def test_the_turn_for_the_second_look_points_an_end_at_the_camera():
    from scipy.spatial.transform import Rotation

    from yodo.policy.yodo_policy import end_to_camera_yaw

    rng = np.random.default_rng(0)
    camera = np.array([0.9, -0.4, 0.8])
    for _ in range(50):
        box = np.eye(4)  # lying: its axis (z) horizontal, at any yaw, somewhere on the table
        yaw = rng.uniform(-np.pi, np.pi)
        box[:3, :3] = Rotation.from_euler("zy", [yaw, 90.0], degrees=[False, True]).as_matrix()
        box[:3, 3] = [rng.uniform(0.3, 0.7), rng.uniform(-0.3, 0.3), 0.01]
        phi = end_to_camera_yaw(box, camera)
        assert abs(phi) <= np.pi / 2 + 1e-12
        axis = Rotation.from_rotvec([0.0, 0.0, phi]).apply(box[:3, 2])
        ray = camera - box[:3, 3]
        # The axis in the vertical plane through the camera: an end faces it.
        assert abs(np.cross(axis[:2], ray[:2])) < 1e-9 * np.linalg.norm(ray[:2])


def test_the_look_turns_the_hold_and_the_trackers_box_over_together():
    policy = _policy(None)
    hold = np.eye(4)
    hold[:3, 3] = [0.001, 0.0, 0.01]
    policy._hand_T_box, policy._carried, policy._seen = hold.copy(), hold.copy(), hold.copy()
    policy._pending = [(0.1, hold.copy()), (0.2, None)]
    policy._turn_over()
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    for h in (policy._hand_T_box, policy._carried, policy._seen, policy._pending[0][1]):
        np.testing.assert_allclose(h, hold @ flip)
    assert policy._pending[1][1] is None
    np.testing.assert_allclose(policy._turned, flip)  # the tracker's results from now on
    np.testing.assert_allclose(policy._hand_T_box[:3, 3], hold[:3, 3])  # the same place


def test_the_second_look_tries_each_end_in_place_then_moved_up_nearer_the_camera_or_aside():
    policy = _policy(None, look_shift_m=0.1)
    camera = np.array([1.05, 0.0, 0.75])
    policy._world_T_camera = np.eye(4)
    policy._world_T_camera[:3, 3] = camera
    box = np.eye(4)
    box[:3, 3] = [0.5, -0.3, 0.09]
    moves = list(policy._look_moves(box, 0.4))
    turns = [t for t, _ in moves]
    assert turns == [0.4] * 8 + [0.4 - np.pi] * 8 + [0.6 * 0.4, 0.6 * (0.4 - np.pi)]
    np.testing.assert_array_equal(moves[0][1], 0.0)  # in place first
    towards = (camera - box[:3, 3])[:2] / np.linalg.norm((camera - box[:3, 3])[:2])
    for _, shift in moves[:16]:
        assert np.linalg.norm(shift) <= 0.15 * np.sqrt(2) + 1e-12
        assert shift[2] >= 0.0  # never lower
        away = shift[:2] @ towards
        assert away >= -1e-12  # never farther from the camera
    assert len({tuple(s) for _, s in moves[:8]}) == 8
    assert [tuple(s) for _, s in moves[:8]] == [tuple(s) for _, s in moves[8:16]]
    for _, shift in moves[16:]:
        np.testing.assert_array_equal(shift, 0.0)
