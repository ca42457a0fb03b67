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


def _slipped(policy, tilt_deg: float, shift_m: float = 0.0) -> np.ndarray:
    """The tracker's hold tilted by tilt_deg about the closing axis (the TCP's y), and shifted,
    since the fingers closed; returns the hold the policy had then."""
    from scipy.spatial.transform import Rotation

    hold = np.eye(4)
    hold[:3, 3] = [0.0, 0.0002, 0.03]
    seen_then = hold.copy()
    seen_then[:3, 3] += [0.0006, 0.0, 0.0]  # the tracker's own bias, which the change cancels
    # The tracker's box turned about the object's axis against the policy's (it does not see
    # that turn): the change is the hand's, whatever the turn.
    seen_then[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(150.0)]).as_matrix()
    pivot = np.eye(4)
    pivot[:3, :3] = Rotation.from_rotvec([0.0, np.radians(tilt_deg), 0.0]).as_matrix()
    pivot[:3, 3] = [shift_m, 0.0, 0.0]
    policy._hand_T_box, policy._lifted, policy._seen = hold.copy(), (hold, seen_then), pivot @ seen_then
    policy._slip()
    return hold


def _tilt_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a[:3, 2] @ b[:3, 2], -1.0, 1.0))))


def test_a_slip_in_the_fingers_on_the_way_to_the_keypose_is_taken():
    policy = _policy(None)
    hold = _slipped(policy, 12.0)
    assert abs(policy.slip_deg - 12.0) < 1e-6
    assert abs(_tilt_deg(policy._hand_T_box, hold) - 12.0) < 1e-6
    seen = policy._seen
    # The hold's axis is where the tracker now sees it against the hand.
    assert _tilt_deg(policy._hand_T_box, seen) < 1e-6


def test_a_change_within_the_trackers_error_on_the_way_leaves_the_hold_rigid():
    policy = _policy(None)
    hold = _slipped(policy, 3.0, shift_m=0.003)
    assert abs(policy.slip_deg - 3.0) < 1e-6
    np.testing.assert_array_equal(policy._hand_T_box, hold)


def test_a_tilt_past_what_a_held_object_does_is_the_trackers_and_is_left_out():
    policy = _policy(None)
    hold = _slipped(policy, 50.0)
    np.testing.assert_array_equal(policy._hand_T_box, hold)
    policy = _policy(None, hold_slip_deg=None)  # the slip check off: held rigid
    hold = _slipped(policy, 12.0)
    np.testing.assert_array_equal(policy._hand_T_box, hold)


def test_the_hold_follows_the_trackers_shift_in_the_hand_whatever_its_turn_about_the_axis():
    from scipy.spatial.transform import Rotation

    policy = _policy(None)
    base = np.eye(4)
    base[:3, 3] = [0.0, 0.0, 0.02]
    for turn_deg in (0.0, 90.0, 180.0, 237.0):
        seen_then = base.copy()
        seen_then[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(turn_deg)]).as_matrix()
        seen = seen_then.copy()
        seen[:3, 3] += [0.0015, -0.0005, 0.0]  # pushed across the shaft in the hand
        policy._reference = (base.copy(), seen_then)
        policy._follow(seen)
        np.testing.assert_allclose(policy._hand_T_box[:3, 3], [0.0015, -0.0005, 0.02], atol=1e-12)
        np.testing.assert_allclose(policy._hand_T_box[:3, :3], np.eye(3), atol=1e-12)
    seen = seen_then.copy()
    seen[:3, 3] += [0.0004, 0.0, 0.0]  # within the tracker's error
    policy._hand_T_box = None
    policy._follow(seen)
    np.testing.assert_array_equal(policy._hand_T_box, base)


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


def test_a_view_with_no_word_on_the_polarity_moves_on_to_the_other_end():
    """Where NUNOCS's axis in the second look's view is not the hold's (a hand over an end), the
    look tries the other end next, not the same view moved a little, and that view decides."""
    from yodo.policy.yodo_policy import end_to_camera_yaw

    policy = _policy(None, look_shift_m=0.05)
    box = np.eye(4)
    box[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # lying
    box[:3, 3] = [0.5, -0.2, 0.09]
    policy._world_T_camera = np.eye(4)
    policy._world_T_camera[:3, 3] = [1.05, 0.3, 0.75]
    policy._intrinsics = None
    policy._hand_T_box = np.eye(4)
    policy._carried, policy._seen, policy._pending = np.eye(4), None, []
    policy.look = SimpleNamespace(start=SimpleNamespace(extents=[0.014, 0.014, 0.05],
                                                        pose=SimpleNamespace(upside_down_p=0.3)))
    policy.arm = SimpleNamespace(fk=lambda q: box.copy())  # the TCP at the box: the hold is eye
    policy.motion = SimpleNamespace(q=np.zeros(7), line_end=lambda q, T, v: q,
                                    move_line=lambda T, v: None)
    policy.masker = SimpleNamespace(in_view=lambda *a: 1000)
    policy._looks_again = lambda T: True
    policy._fresh = lambda: None
    policy.cell = SimpleNamespace(observe=lambda: None)
    policy._near_hold = lambda obs, T: (np.zeros((500, 3)), np.eye(4))
    says = iter([None, 0.99])  # the first view: no word; the other end's: upside down
    policy._upside_down_seen = lambda pts, camera_T_box: next(says)

    assert policy._look_at_the_ends()
    phi = end_to_camera_yaw(box, policy._world_T_camera[:3, 3])
    np.testing.assert_allclose(np.radians(policy.polarity_look["turns_deg"]),
                               [phi, phi - np.copysign(np.pi, phi)])
    assert policy.polarity_look["turned_over"]
