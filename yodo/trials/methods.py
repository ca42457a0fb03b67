"""The methods a trial can run, by name (``yodo trials method=<name>``): each a factory of a
policy from the cell, the models the method knows beforehand, the task, the trial's seed and the
policy's settings (``policy.*``: every method's; the method sets what makes it that method),
with the trained model it needs (``model``: NUNOCS, a baseline's keypoint net, or DON's
descriptor net with the task's keypoints) and whether
it follows the parsed demo. A policy has ``run()`` (its motions, raising where it cannot go on)
and reports ``phase``, ``subgoal``, ``timings``, ``last_inch_s``, ``look`` (its first look) and
``tracked``."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Callable

from yodo.errors import ConfigError


@dataclass(frozen=True)
class Method:
    make: Callable  # (cell, models, task, seed, YodoPolicyConfig) -> policy
    model: str  # "nunocs" | "kpam" | "kpam2" | "don": the trained model it loads
    demo: bool  # whether it follows the parsed demo


def _yodo(tracking: bool):
    def make(cell, models, task: str, seed: int, settings):
        from yodo.policy.yodo_policy import YodoPolicy

        return YodoPolicy(cell, models, task, replace(settings, tracking=tracking, seed=seed))

    return make


def _kpam(variant: str, bc: bool):
    def make(cell, models, task: str, seed: int, settings):
        from yodo.baselines.kpam.policy import KpamPolicy, KpamPolicyConfig

        shared = {f.name: getattr(settings, f.name) for f in fields(settings)}
        return KpamPolicy(cell, models, task, KpamPolicyConfig(**{
            **shared, "variant": variant, "bc": bc, "tracking": False, "finger_centring": False,
            "seed": seed}))

    return make


METHODS = {
    "ours": Method(_yodo(tracking=True), "nunocs", True),
    "ours_no_tracking": Method(_yodo(tracking=False), "nunocs", True),
    "kpam": Method(_kpam("kpam", bc=False), "kpam", False),
    "kpam_bc": Method(_kpam("kpam", bc=True), "kpam", True),
    "kpam2": Method(_kpam("kpam2", bc=False), "kpam2", False),
    "kpam2_bc": Method(_kpam("kpam2", bc=True), "kpam2", True),
    "don": Method(_kpam("don", bc=False), "don", False),
    "don_bc": Method(_kpam("don", bc=True), "don", True),
}


def method(name: str) -> Method:
    if name not in METHODS:
        raise ConfigError("method", f"unknown method {name!r}; known: {', '.join(METHODS)}")
    return METHODS[name]
