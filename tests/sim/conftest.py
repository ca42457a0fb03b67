"""Sim tests on the session's built assets (`assets_dir`: one folder with a link per category)."""

from __future__ import annotations

import pytest


@pytest.fixture
def make_env(assets_dir):
    import gymnasium as gym

    import yodo.sim.tasks  # noqa: F401  (registers the ids)
    from yodo.sim.tasks.base import TaskConfig

    envs = []

    def make(env_id: str, **task_kwargs):
        env = gym.make(env_id, task=TaskConfig(assets_dir=str(assets_dir), **task_kwargs))
        envs.append(env)
        return env.unwrapped

    yield make
    for env in envs:
        env.close()
