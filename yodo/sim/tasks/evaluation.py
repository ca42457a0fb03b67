"""Evaluate any policy on the task envs through the gym API, with ManiSkill's conventions.

``make_env`` gives the standard gymnasium env (ManiSkill's ``CPUGymWrapper``: numpy, no batch
axis), recording ``success_once`` and ``success_at_end`` with terminations ignored, as
ManiSkill evaluates. ``evaluate`` runs episodes over the test instances, one seeded placement
each, and returns one row per episode. A policy is an ``obs -> action`` callable wrapped by
``stepping``, or an episode driver ``(env, obs) -> None`` that steps the env itself, as
``oracle_episode`` does with the privileged oracle.
"""

from __future__ import annotations

from typing import Callable

import gymnasium as gym
import numpy as np
import pandas as pd
from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

import yodo.sim.tasks  # noqa: F401  (registers the ids)
from yodo.errors import YodoError
from yodo.sim.tasks.base import TaskConfig


def make_env(env_id: str, *, assets_dir: str = "results/assets", task: TaskConfig | None = None,
             **kwargs) -> gym.Env:
    """gym.make(env_id, ...) as a standard single gymnasium env; kwargs: obs_mode,
    control_mode, reward_mode, render_mode."""
    task = task or TaskConfig(assets_dir=assets_dir)
    return CPUGymWrapper(gym.make(env_id, task=task, **kwargs), ignore_terminations=True,
                         record_metrics=True)


def stepping(policy: Callable, max_steps: int | None = None) -> Callable:
    """An episode driver from an obs -> action policy: steps until truncation or max_steps."""
    def run(env, obs):
        limit = max_steps or env.spec.max_episode_steps
        for _ in range(limit):
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                return
    return run


def oracle_episode(env, obs) -> None:
    """The privileged oracle (yodo.sim.oracle) acting through env.step (``pd_joint_pos``)."""
    from yodo.sim.oracle import Oracle

    base = env.unwrapped
    if base.control_mode != "pd_joint_pos":
        raise YodoError(f"the oracle commands joint positions: make the env with "
                        f"control_mode='pd_joint_pos', not {base.control_mode!r}")
    half = base.agent.spec.half_stroke_m

    def command(q, opening_half_m):
        gripper = 2.0 * float(opening_half_m) / half - 1.0
        env.step(np.concatenate([q, [gripper]]).astype(np.float32))

    Oracle(base, command=command).run()


def evaluate(env, episode: Callable, *, instances: list[str] | None = None,
             episodes_per_instance: int = 1, seed: int = 0) -> pd.DataFrame:
    """One row per episode: instance, seed, success_once, success_at_end, return, steps,
    failure_reason (at the end). instances: default the category's test split."""
    base = env.unwrapped
    names = instances or base.test_instances()
    rows = []
    for k, name in enumerate(names):
        for j in range(episodes_per_instance):
            s = seed + k * episodes_per_instance + j
            obs, _ = env.reset(seed=s, options=dict(instance=name))
            episode(env, obs)
            # success_once is the wrapper's record over the steps; at the end, the env's check
            # now is what ManiSkill's success_at_end reads from the last step's info.
            success_at_end, reason = base.verdict()
            rows.append(dict(instance=name, seed=s, success_once=bool(env.success_once),
                             success_at_end=bool(success_at_end), failure_reason=reason,
                             steps=len(env.returns), **{"return": float(np.sum(env.returns))}))
    return pd.DataFrame(rows)
