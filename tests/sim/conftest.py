"""Sim tests on the session's built assets (one folder with a link per category)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def assets_root(built_assets, tmp_path_factory):
    root = tmp_path_factory.mktemp("assets_root")
    for category, (manifest_dir, _) in built_assets.items():
        (root / category).symlink_to(manifest_dir)
    return root


@pytest.fixture
def make_env(assets_root):
    import gymnasium as gym

    import yodo.sim.tasks  # noqa: F401  (registers the ids)
    from yodo.sim.tasks.base import TaskConfig

    envs = []

    def make(env_id: str, **task_kwargs):
        env = gym.make(env_id, task=TaskConfig(assets_dir=str(assets_root), **task_kwargs))
        envs.append(env)
        return env.unwrapped

    yield make
    for env in envs:
        env.close()
