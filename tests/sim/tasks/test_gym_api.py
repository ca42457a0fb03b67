"""The task envs as benchmark envs for outside policies: gymnasium's checker in every observation
mode, the controllers, the dense reward along an oracle episode, rendering and evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yodo.sim.tasks import TASK_IDS

MODES = ("state", "state_dict", "sensor_data", "pointcloud")


def small_camera():
    """A quarter of the cell camera's pixels, same field of view: the checker's dozen resets
    and steps, not the resolution, are what these tests are about."""
    from yodo.sim.camera import CameraConfig

    return CameraConfig(width=160, height=120, fx=175.0, fy=175.0, cx=79.5, cy=59.5)


@pytest.fixture
def gym_env(assets_dir):
    from yodo.sim.tasks.base import TaskConfig
    from yodo.sim.tasks.evaluation import make_env

    envs = []

    def make(env_id, camera=None, **kwargs):
        task = TaskConfig(assets_dir=str(assets_dir), **({"camera": camera} if camera else {}))
        env = make_env(env_id, task=task, **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", sorted(TASK_IDS.values()))
def test_gymnasiums_env_checker_passes(gym_env, env_id, mode):
    from gymnasium.utils.env_checker import check_env

    env = gym_env(env_id, small_camera(), obs_mode=mode, reward_mode="normalized_dense")
    # Its render and close checks make the env again from env.spec, which ManiSkill's own
    # TimeLimitWrapper cannot be remade from (it records no constructor arguments): rendering
    # is checked through the wrapper below (test_rgb_array_...), and closing twice here.
    check_env(env, skip_render_check=True, skip_close_check=True)
    obs, _ = env.reset(seed=3)
    assert obs in env.observation_space
    if mode == "state_dict":
        assert {"tcp_pose", "obj_pose", "receptacle_pose"} <= set(obs["extra"])
    if mode == "sensor_data":
        data = obs["sensor_data"]["cell_camera"]
        assert data["gray"].shape == (120, 160, 1) and data["gray"].dtype == np.uint8
        assert (data["depth"] > 0).mean() > 0.5
        assert "obj_pose" not in obs["extra"]  # the camera modes carry no ground truth
    if mode == "pointcloud":
        xyzw = obs["pointcloud"]["xyzw"]
        seen = xyzw[xyzw[:, 3] == 1, :3]
        assert len(seen) > 0.5 * len(xyzw) and abs(np.median(seen[:, 2])) < 0.05  # the table top
    env.close()
    env.close()


def test_the_state_has_the_poses_and_the_tasks_parameters(gym_env):
    env = gym_env("YODO-BatteryAssembly-v1", obs_mode="state_dict")
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    p = obs["extra"]["obj_pose"]
    np.testing.assert_allclose(p[:3], base.object_pose[:3, 3], atol=1e-6)
    R = Rotation.from_quat(p[[4, 5, 6, 3]]).as_matrix()  # wxyz
    np.testing.assert_allclose(R, base.object_pose[:3, :3], atol=1e-5)
    np.testing.assert_allclose(obs["extra"]["tcp_pose"][:3], base.agent.link_pose("tcp")[:3, 3], atol=1e-6)
    assert obs["extra"]["task"]["spring_compression_m"] == pytest.approx(0.0, abs=2e-4)
    flat = gym_env("YODO-GearInsertion-v1", obs_mode="state")
    state, _ = flat.reset(seed=0)
    assert state.shape == (13 + 9 + 3 * 7 + 1,)  # qpos, qvel, three poses, the clearance
    assert state[-1] == pytest.approx(flat.unwrapped.episode.receptacle["clearance_mm"])


def test_privileged_observations_raise_inside_a_policy_step(gym_env):
    from yodo.sim.tasks.base import GroundTruthError

    env = gym_env("YODO-GearInsertion-v1", obs_mode="state")
    env.reset(seed=0)
    with env.unwrapped.policy_step(), pytest.raises(GroundTruthError):
        env.unwrapped.get_obs()
    camera = gym_env("YODO-GearInsertion-v1", small_camera(), obs_mode="sensor_data")
    camera.reset(seed=0)
    with camera.unwrapped.policy_step():
        camera.unwrapped.get_obs()  # what a camera sees is no ground truth


@pytest.mark.parametrize("seed", [0, 1])
def test_seeded_resets_and_steps_are_deterministic_in_the_camera_modes(gym_env, seed):
    env = gym_env("YODO-BatteryStanding-v1", small_camera(), obs_mode="sensor_data")
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        frames = [obs["sensor_data"]["cell_camera"]["depth"]]
        for _ in range(5):
            obs, *_ = env.step(env.action_space.sample())
            frames.append(obs["sensor_data"]["cell_camera"]["depth"])
        runs.append(np.stack(frames))
    assert np.array_equal(runs[0], runs[1])


def _flat(x, prefix=""):
    if isinstance(x, dict):
        return {k2: v2 for k, v in x.items() for k2, v2 in _flat(v, f"{prefix}{k}/").items()}
    return {prefix: x.clone() if hasattr(x, "clone") else x}  # elapsed_steps is live


@pytest.mark.parametrize("mode,reward_mode", [("state", "normalized_dense"), ("state_dict", "dense"),
                                              ("state", "sparse")])
def test_the_lean_step_returns_what_maniskills_step_returns(gym_env, mode, reward_mode):
    """YodoTaskEnv.step skips ManiSkill's torch round trips: the same seeded episode through
    ManiSkill's BaseEnv.step gives the same observations, rewards, flags and info, bit for bit."""
    import torch
    from mani_skill.envs.sapien_env import BaseEnv

    runs = []
    for step in ("lean", "maniskill"):
        env = gym_env("YODO-BatteryAssembly-v1", obs_mode=mode, reward_mode=reward_mode).unwrapped
        env.reset(seed=4)
        rng = np.random.default_rng(4)
        out = []
        for _ in range(30):
            a = rng.uniform(-1, 1, env.single_action_space.shape).astype(np.float32)
            result = env.step(a) if step == "lean" else BaseEnv.step(env, a)
            out.append(_flat(dict(zip(("obs", "reward", "terminated", "truncated", "info"), result))))
        runs.append(out)
    for lean, ref in zip(*runs):
        assert lean.keys() == ref.keys()
        for key, value in ref.items():
            if isinstance(value, torch.Tensor):
                assert value.dtype == lean[key].dtype and value.shape == lean[key].shape, key
                assert torch.equal(value, lean[key]), key
            else:
                assert value == lean[key], key


def _hold(env, steps: int = 40) -> None:
    """Let the arm settle on the targets the controller just wrote."""
    base = env.unwrapped
    q = base.agent.controller.controllers["arm"].target_q
    for _ in range(steps):
        base.command(q, base.agent.gripper.opening_target)


def test_the_ee_delta_controller_moves_the_tcp_by_the_commanded_step(gym_env):
    env = gym_env("YODO-GearInsertion-v1", obs_mode="state", control_mode="pd_ee_delta_pose")
    env.reset(seed=0)
    base = env.unwrapped
    assert env.action_space.shape == (7,) and env.action_space.low.min() == -1.0
    before = base.agent.link_pose("tcp")
    env.step(np.array([0.4, -0.3, 0.2, 0.0, 0.0, 0.5, -1.0], np.float32))
    assert base.agent.gripper.opening_target == pytest.approx(0.0)  # -1: closed
    _hold(env)
    after = base.agent.link_pose("tcp")
    np.testing.assert_allclose(after[:3, 3] - before[:3, 3], [0.04, -0.03, 0.02], atol=1e-3)
    turned = after[:3, :3] @ before[:3, :3].T  # about the base's axes, at the TCP
    np.testing.assert_allclose(Rotation.from_matrix(turned).as_euler("XYZ"), [0, 0, 0.05], atol=5e-3)


def test_the_joint_delta_controller_moves_each_joint_by_the_commanded_step(gym_env):
    env = gym_env("YODO-GearInsertion-v1", obs_mode="state", control_mode="pd_joint_delta_pos")
    env.reset(seed=0)
    base = env.unwrapped
    q0 = base.agent.arm_qpos()
    a = np.array([0.5, -0.5, 0.2, 1.0, -1.0, 0.3, 0.0, 1.0], np.float32)
    env.step(a)
    assert base.agent.gripper.opening_target == pytest.approx(base.agent.spec.half_stroke_m)
    _hold(env)
    np.testing.assert_allclose(base.agent.arm_qpos() - q0, 0.1 * a[:7], atol=2e-3)


def test_the_dense_reward_rises_along_an_oracle_episode_and_success_is_its_maximum(gym_env):
    from yodo.sim.tasks.evaluation import evaluate, oracle_episode

    env = gym_env("YODO-BatteryStanding-v1", obs_mode="state", control_mode="pd_joint_pos",
                  reward_mode="normalized_dense")
    (row,) = evaluate(env, oracle_episode, instances=["battery3"]).to_dict("records")
    assert row["success_once"] and row["success_at_end"], row
    r = np.ravel(env.returns)
    assert r[0] < 0.05 and r[-1] == 1.0 and r.max() == 1.0
    # Through reach, grasp, lift, align and insert: a window's mean never falls far below
    # the best before it (carrying the cell low while turning it upright costs some lift).
    means = [w.mean() for w in np.array_split(r, 10)]
    assert all(m > max(means[:k]) - 0.1 for k, m in enumerate(means) if k)
    assert means[-1] == pytest.approx(1.0)


def test_rgb_array_renders_the_ray_cast_view_and_record_episode_writes_a_video(assets_dir, tmp_path):
    import gymnasium as gym
    from gymnasium.utils.passive_env_checker import env_render_passive_checker
    from mani_skill.utils.wrappers import RecordEpisode
    from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

    from yodo.sim.tasks.base import TaskConfig

    task = TaskConfig(assets_dir=str(assets_dir), camera=small_camera())
    env = gym.make("YODO-GearInsertion-v1", task=task, render_mode="rgb_array")
    env = RecordEpisode(env, str(tmp_path), save_trajectory=False, video_fps=10)
    wrapped = CPUGymWrapper(env)
    try:
        wrapped.reset(seed=0)
        image = env_render_passive_checker(wrapped)
        assert image.shape == (120, 160, 3) and image.dtype == np.uint8 and image.std() > 5
        for _ in range(4):
            wrapped.step(wrapped.action_space.sample())
    finally:
        wrapped.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_evaluate_runs_a_policy_over_instances(gym_env):
    from yodo.sim.tasks.evaluation import evaluate, stepping

    env = gym_env("YODO-GearInsertion-v1", obs_mode="state")
    env.action_space.seed(0)
    table = evaluate(env, stepping(lambda obs: env.action_space.sample(), max_steps=5),
                     instances=["gear3"], episodes_per_instance=2)
    assert list(table["seed"]) == [0, 1] and list(table["steps"]) == [5, 5]
    assert not table["success_once"].any() and not table["success_at_end"].any()


def test_held_needs_the_fingers_stopped_short_and_the_tcp_inside_the_object():
    from yodo.sim.tasks.rewards import held

    bounds = [[-0.01, -0.01, 0.0], [0.01, 0.01, 0.06]]  # a cell standing on its end
    T = np.eye(4)
    T[:3, 3] = [0.5, 0.0, 0.0]
    assert held([0.5, 0.0, 0.03], T, bounds, [0.009, 0.009], 0.0)  # closed on it
    assert not held([0.5, 0.0, 0.03], T, bounds, [0.0005, 0.0005], 0.0)  # closed on nothing
    assert not held([0.5, 0.0, 0.03], T, bounds, [0.025, 0.025], 0.025)  # open around it
    assert not held([0.5, 0.05, 0.03], T, bounds, [0.009, 0.009], 0.0)  # beside it
