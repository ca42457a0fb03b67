"""`yodo bench envs`: control steps per second of the task envs through the gym API, one core.

Each env in each observation mode runs ``steps`` seeded random actions through ``env.step``
(``physx_cpu``): the controller, the physics, the success check, the reward and the
observation, as an RL loop pays for them. Each rate is the median of ``repeats`` runs from a
seeded reset (the host's speed drifts by tens of percent from one minute to the next), taken
two ways on the same env:

- ``env``: the env as ``gym.make`` returns it (ManiSkill's TimeLimitWrapper, tensors with a
  batch axis of 1), as ManiSkill's own CPU figures are taken;
- ``cpu_gym``: through ManiSkill's ``CPUGymWrapper`` (numpy, no batch axis, the episode
  metrics), as ``yodo.sim.tasks.evaluation.make_env`` gives it.

Figures: ``steps_per_s`` and ``steps_per_s_cpu_gym`` per mode (the slowest env's);
``by_env`` (every env and mode: both rates, the seconds of a reset, and ``physics_share``,
the fraction of a step spent in PhysX); ``by_controller`` (``state`` mode, first env, the
``env`` rate of each controller); ``targets`` (issue 21: state 500, sensor_data 30).

Args: steps=N (default 200), repeats=N (default 3), envs=a,b (default all three tasks),
modes=a,b (default state,state_dict,sensor_data,pointcloud), control=NAME (default
pd_joint_delta_pos), seed=N, assets=DIR (default results/assets).
"""

from __future__ import annotations

import statistics
import time

DEFAULTS = dict(steps=200, repeats=3, envs="gear_insertion,battery_standing,battery_assembly",
                modes="state,state_dict,sensor_data,pointcloud", control="pd_joint_delta_pos",
                seed=0, assets="results/assets")
TARGETS = dict(state=500.0, sensor_data=30.0)


class _PhysicsClock:
    """Wall time inside PhysX's step, wrapped around the scene's system."""

    def __init__(self, px):
        self._px, self.seconds = px, 0.0

    def step(self):
        t0 = time.perf_counter()
        self._px.step()
        self.seconds += time.perf_counter() - t0

    def __getattr__(self, name):
        return getattr(self._px, name)


def _steps_per_s(env, stepped, actions, seed: int, clock: bool = False) -> tuple[float, float]:
    """(steps per second, the fraction of the time in PhysX if ``clock``, else 0)."""
    env.reset(seed=seed)  # a reset rebuilds the scene: the clock goes on the new one
    scene = env.unwrapped.scene
    physics = scene.px = _PhysicsClock(scene.px) if clock else scene.px
    t0 = time.perf_counter()
    for a in actions:
        stepped.step(a)
    wall = time.perf_counter() - t0
    return len(actions) / wall, (physics.seconds / wall if clock else 0.0)


def _rates(env_id: str, mode: str, control: str, opts: dict) -> dict:
    from yodo.sim.tasks.evaluation import make_env

    wrapped = make_env(env_id, assets_dir=opts["assets"], obs_mode=mode, control_mode=control,
                       reward_mode="normalized_dense")
    try:
        t0 = time.perf_counter()
        wrapped.reset(seed=opts["seed"])
        reset_s = time.perf_counter() - t0
        wrapped.action_space.seed(opts["seed"])
        actions = [wrapped.action_space.sample() for _ in range(opts["steps"])]
        rates = dict(env=[], cpu_gym=[])
        for r in range(opts["repeats"]):  # alternated: both see the same drift of the host
            rates["env"].append(_steps_per_s(wrapped, wrapped.env, actions, opts["seed"] + r)[0])
            rates["cpu_gym"].append(_steps_per_s(wrapped, wrapped, actions, opts["seed"] + r)[0])
        share = _steps_per_s(wrapped, wrapped.env, actions, opts["seed"], clock=True)[1]
    finally:
        wrapped.close()
    return dict(env=statistics.median(rates["env"]), cpu_gym=statistics.median(rates["cpu_gym"]),
                reset_s=reset_s, physics_share=share)


def run(args: list[str]) -> dict:
    from yodo.cores import pin_one_core

    pin_one_core(0)  # before Open3D loads (yodo.cores)
    import torch

    from yodo.bench.options import parse
    from yodo.errors import ConfigError
    from yodo.sim.controllers import CONTROL_MODES
    from yodo.sim.tasks import TASK_IDS
    from yodo.sim.tasks.observations import OBS_MODES

    opts, _ = parse(args, DEFAULTS, minimum=dict(steps=1, repeats=1))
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
    by_controller = {c: _rates(first, "state", c, opts)["env"] for c in CONTROL_MODES}
    return dict(
        steps_per_s={mode: min(by_env[name][mode]["env"] for name in envs) for mode in modes},
        steps_per_s_cpu_gym={mode: min(by_env[name][mode]["cpu_gym"] for name in envs)
                             for mode in modes},
        by_env=by_env,
        by_controller=by_controller,
        targets=TARGETS,
        steps=opts["steps"], repeats=opts["repeats"], control=opts["control"],
        sim_backend="physx_cpu", cores=1,
    )
