"""`yodo bench envs`: control steps per second of the task envs through the gym API, one core.

Each env in each observation mode runs ``steps`` seeded random actions through ``env.step``
(ManiSkill's CPU gym wrapper, ``physx_cpu``): the controller, the physics, the success check,
the reward and the observation, as an RL loop pays for them. Figures:

- ``steps_per_s``: per mode, the slowest env's rate (wall);
- ``by_env``: every env and mode, wall and CPU rates, and the seconds of a reset (ManiSkill
  rebuilds the scene for each episode's instance);
- ``by_controller``: in ``state`` mode on the first env, each controller's rate;
- ``targets``: the rates issue 21 asks for (state 500, sensor_data 30).

Args: steps=N (default 200), envs=a,b (default all three tasks), modes=a,b (default state,
state_dict,sensor_data,pointcloud), control=NAME (default pd_joint_delta_pos), seed=N,
assets=DIR (default results/assets).
"""

from __future__ import annotations

import time

DEFAULTS = dict(steps=200, envs="gear_insertion,battery_standing,battery_assembly",
                modes="state,state_dict,sensor_data,pointcloud", control="pd_joint_delta_pos",
                seed=0, assets="results/assets")
TARGETS = dict(state=500.0, sensor_data=30.0)


def _rates(env_id: str, mode: str, control: str, opts: dict) -> dict:
    from yodo.sim.tasks.evaluation import make_env

    env = make_env(env_id, assets_dir=opts["assets"], obs_mode=mode, control_mode=control,
                   reward_mode="normalized_dense")
    try:
        t0 = time.perf_counter()
        env.reset(seed=opts["seed"])
        reset_s = time.perf_counter() - t0
        env.action_space.seed(opts["seed"])
        actions = [env.action_space.sample() for _ in range(opts["steps"])]
        t0, c0 = time.perf_counter(), time.process_time()
        for a in actions:
            env.step(a)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        env.close()
    return dict(wall=opts["steps"] / wall, cpu=opts["steps"] / cpu, reset_s=reset_s)


def run(args: list[str]) -> dict:
    from yodo.cores import pin_one_core

    pin_one_core(0)  # before Open3D loads (yodo.cores)
    import torch

    from yodo.bench.options import parse
    from yodo.errors import ConfigError
    from yodo.sim.controllers import CONTROL_MODES
    from yodo.sim.tasks import TASK_IDS
    from yodo.sim.tasks.observations import OBS_MODES

    opts, _ = parse(args, DEFAULTS, minimum=dict(steps=1))
    envs = [e for e in opts["envs"].split(",") if e]
    modes = [m for m in opts["modes"].split(",") if m]
    for name in envs:
        if name not in TASK_IDS:
            raise ConfigError("envs", f"unknown task {name!r}; known: {', '.join(TASK_IDS)}")
    for mode in modes:
        if mode not in OBS_MODES or mode == "none":
            raise ConfigError("modes", f"unknown observation mode {mode!r}; known: "
                                       f"{', '.join(m for m in OBS_MODES if m != 'none')}")
    if opts["control"] not in CONTROL_MODES:
        raise ConfigError("control", f"unknown controller {opts['control']!r}; known: "
                                     f"{', '.join(CONTROL_MODES)}")
    torch.set_num_threads(1)
    by_env = {name: {mode: _rates(TASK_IDS[name], mode, opts["control"], opts) for mode in modes}
              for name in envs}
    first = TASK_IDS[envs[0]]
    by_controller = {c: _rates(first, "state", c, opts)["wall"] for c in CONTROL_MODES}
    return dict(
        steps_per_s={mode: min(by_env[name][mode]["wall"] for name in envs) for mode in modes},
        by_env=by_env,
        by_controller=by_controller,
        targets=TARGETS,
        steps=opts["steps"], control=opts["control"], sim_backend="physx_cpu", cores=1,
    )
