"""The methods a trial can run, by name (``yodo trials method=<name>``): each a factory of a
policy from the cell, the models the method knows beforehand, the task and the trial's seed.
A policy has ``run()`` (its motions, raising where it cannot go on) and reports ``phase``,
``subgoal``, ``timings``, ``last_inch_s``, ``look`` (its first look) and ``tracked``."""

from __future__ import annotations

from yodo.errors import ConfigError


def _yodo(tracking: bool):
    def make(cell, models, task: str, seed: int):
        from yodo.policy.yodo_policy import YodoPolicy, YodoPolicyConfig

        return YodoPolicy(cell, models, task, YodoPolicyConfig(tracking=tracking, seed=seed))

    return make


METHODS = {
    "ours": _yodo(tracking=True),
    "ours_no_tracking": _yodo(tracking=False),
}


def method(name: str):
    if name not in METHODS:
        raise ConfigError("method", f"unknown method {name!r}; known: {', '.join(METHODS)}")
    return METHODS[name]
