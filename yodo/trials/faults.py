"""Seeded fault injection into trials (``trials.fault.one_in=N``): proof that a trial that
raises is a recorded failure (``failure_reason`` "error", with the message) and never takes its
job down.

About one trial in N, drawn from its placement seed alone, raises ``InjectedFault`` from a
control listener at a seeded control step: from inside the simulation step that the policy
called, where a PhysX or a NaN fault would surface. The default, 0, injects nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yodo.errors import require


@dataclass
class FaultConfig:
    one_in: int = 0  # inject into about one trial in one_in (0: never)
    steps: tuple[int, int] = (1, 100)  # the control step it raises at, uniform (the policy's first moves)


class InjectedFault(RuntimeError):
    pass


def validate(cfg: FaultConfig, prefix: str = "fault") -> None:
    require(cfg.one_in >= 0, f"{prefix}.one_in", f"must be >= 0 (0: no faults), got {cfg.one_in}")
    a, b = cfg.steps
    require(1 <= a <= b, f"{prefix}.steps", f"must be a range [low, high] with 1 <= low <= high, got {[a, b]}")


class Fault:
    """A control listener of the harness: raises at its step if this trial was drawn."""

    def __init__(self, cfg: FaultConfig, seed: int):
        rng = np.random.default_rng([int(seed), 0xFA17])
        self.drawn = cfg.one_in > 0 and rng.integers(cfg.one_in) == 0
        self.step = int(rng.integers(cfg.steps[0], cfg.steps[1] + 1))
        self.steps = 0
        self.fired = False

    def __call__(self) -> None:
        self.steps += 1
        if self.drawn and not self.fired and self.steps >= self.step:
            self.fired = True
            raise InjectedFault(f"injected fault at control step {self.step} (trials.fault)")

    def record(self) -> dict:
        return dict(drawn=bool(self.drawn), step=self.step, fired=self.fired)
