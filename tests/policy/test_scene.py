import numpy as np
import pytest
import trimesh

from yodo.perception.robot_mask import RobotMasker
from yodo.policy.observe import robot_free
from yodo.policy.scene import perceive_obstacles


@pytest.mark.parametrize("wall", [False, True])
def test_the_wall_is_perceived_and_nothing_else_is(assets_dir, wall):
    from yodo.sim.oracle_stage import make_env

    env = make_env("gear_insertion", assets_dir=str(assets_dir), obstacle=wall)
    try:
        env.reset(seed=4, options=dict(instance="gear2", clearance_mm=0.5))
        obs = env.observe()
        mask = obs.frame.segmentation == env._camera[0].actor_ids()["object"]
        mesh = trimesh.load(env._root / env.episode.receptacle["mesh"], force="mesh")
        truth = env.receptacle_pose  # here the estimate is the truth: the world is the test
        world = perceive_obstacles(robot_free(obs, RobotMasker(None)), receptacle_mesh=mesh,
                                   world_T_receptacle=truth, object_mask=mask)
        names = [o["name"] for o in world]
        assert names[:2] == ["table", "receptacle"]
        clusters = [o for o in world if o["name"].startswith("cluster")]
        if not wall:
            assert clusters == []
            return
        assert len(clusters) == 1
        lo, hi = clusters[0]["mesh"].bounds
        size, centre = np.array(env.task.obstacle_size_m), np.r_[env.task.obstacle_center_xy_m, 0.1]
        assert np.all(lo <= centre) and np.all(centre <= hi)
        # Seen from one side and dropped to the table, it spans the wall's box to a centimetre
        # across and up; along it, the 2 cm nearest the robot's base are out of the camera's view.
        assert np.all(np.abs((hi - lo) - size)[1:] < 0.01), (hi - lo, size)
        assert (hi - lo)[0] > 0.9 * size[0]
    finally:
        env.close()
