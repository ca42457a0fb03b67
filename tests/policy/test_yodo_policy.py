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
