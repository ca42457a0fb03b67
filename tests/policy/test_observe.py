import numpy as np
import pytest

from yodo.perception.cloud import PerceptionError
from yodo.perception.robot_mask import RobotMasker
from yodo.perception.segmentation import object_on_table
from yodo.policy.observe import ObserveConfig, robot_free


@pytest.mark.parametrize("task,instance", [("gear_insertion", "gear4"), ("battery_standing", "battery3")])
def test_the_first_look_finds_the_test_object_alone(assets_dir, task, instance):
    from yodo.sim.oracle_stage import make_env

    env = make_env(task, assets_dir=str(assets_dir))
    try:
        env.reset(seed=3, options=dict(instance=instance))
        obs = env.observe()
        truth = obs.frame.segmentation == env._camera[0].actor_ids()["object"]
        background = env.background_depth()
        cfg = ObserveConfig()
        frame = robot_free(obs, RobotMasker(None))
        seg = object_on_table(frame, background_depth=background, cfg=cfg.segmentation,
                              max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
        # All of it is the object, and the object keeps most of its pixels (a 6 mm gear too):
        # the plane takes its lowest 2 mm, nothing else.
        assert (seg.mask & truth).sum() == seg.size and seg.size >= 0.5 * truth.sum()
        empty = robot_free(obs, RobotMasker(None))
        empty.depth = background.copy()
        with pytest.raises(PerceptionError, match="no object on the table"):
            object_on_table(empty, background_depth=background, cfg=cfg.segmentation,
                            max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
    finally:
        env.close()


def test_a_lying_cylinder_is_recentred_on_its_axis():
    import numpy as np

    from yodo.policy.observe import centre_on_axis

    # The upper half of a lying cylinder (r 7 mm, 50 mm along x), its axis 7 mm above the table.
    rng = np.random.default_rng(0)
    s = rng.uniform(-0.025, 0.025, 4000)
    a = rng.uniform(0.0, np.pi, 4000)
    axis_at = np.array([0.5, 0.1, 0.007])
    pts = axis_at + np.c_[s, 0.007 * np.cos(a), 0.007 * np.sin(a)]
    guess = np.eye(4)
    guess[:3, :3] = [[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]  # z along the cell, the world x
    guess[:3, 3] = axis_at + [0.002, 0.0025, 0.002]  # NUNOCS: millimetres off, towards the top
    T = centre_on_axis(pts, guess)
    assert np.linalg.norm(T[:3, 3] - axis_at) < 1e-4
    assert T[:3, 2] @ [1.0, 0, 0] > 0.9999  # the polarity is kept
    upright = np.eye(4)  # a gear on its face is left as it is
    assert np.array_equal(centre_on_axis(pts, upright), upright)
