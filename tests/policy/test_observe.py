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
