import numpy as np
import trimesh

from yodo.perception.robot_mask import RobotMasker
from yodo.policy.first_look import first_look
from yodo.policy.reprojection import DemoTrajectory
from yodo.robot.cell_urdf import GripperSpec


def test_the_first_look_plans_a_test_gear_down_its_shaft(assets_dir, gear_parsed_demo,
                                                          gear_nunocs_dir):
    from yodo.nunocs.infer import load_model
    from yodo.sim.oracle_stage import make_env

    demo = DemoTrajectory.load(gear_parsed_demo / "parsed.npz", task="gear_insertion")
    model = load_model(gear_nunocs_dir / "gear" / "model.pt")
    env = make_env("gear_insertion", assets_dir=str(assets_dir))
    try:
        env.reset(seed=5, options=dict(instance="gear3", clearance_mm=0.5))
        rec = env.episode.receptacle
        mesh = trimesh.load(env._root / rec["mesh"], force="mesh")
        background = env.background_depth()
        with env.policy_step():  # nothing of the truth on the way
            look = first_look(env.observe(), background, task="gear_insertion",
                              nunocs_model=model, demo=demo, receptacle_mesh=mesh,
                              receptacle_kind=rec["kind"], masker=RobotMasker(None),
                              spec=GripperSpec())
        shaft = np.linalg.inv(env.receptacle_pose) @ look.targets[-1]
        # The last sub-goal has the gear level, down the shaft and on its axis: the demo's
        # last anchor, the centre of its lower face on the base, carried through the test
        # gear's box (a point of the rim would put a gear of another size mm off the axis).
        top = (rec["params"]["base_height_mm"] + rec["params"]["shaft_length_mm"]) * 1e-3
        assert shaft[2, 3] < top and np.degrees(np.arccos(abs(shaft[2, 2]))) < 5.0
        assert np.linalg.norm(shaft[:2, 3]) < 1.5e-3, shaft[:3, 3]
        assert np.allclose(look.world_T_receptacle[:3, 2], [0, 0, 1], atol=0.01)
        assert len(look.grasps) == 1 and [o["name"] for o in look.obstacles] == ["table", "receptacle"]
        assert len(look.targets) == len(demo.subgoals)
    finally:
        env.close()
