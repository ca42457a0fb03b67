"""Errors that the CLI turns into one readable line and a non-zero exit."""


class YodoError(Exception):
    """A user-facing failure: bad config, missing or corrupt artifact, impossible request."""

    exit_code = 1


class ConfigError(YodoError):
    """A config value that is unknown, of the wrong type, or out of range. Names the key."""

    exit_code = 2

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)


class ArtifactError(YodoError):
    """A missing or corrupt artifact. Says which file, and which rule produces it."""

    exit_code = 3


def require(condition: bool, key: str, message: str) -> None:
    if not condition:
        raise ConfigError(key, message)


def require_positive_ints(values, key: str) -> None:
    require(len(values) > 0, key, "must be a non-empty list")
    for v in values:
        require(isinstance(v, int) and not isinstance(v, bool) and v > 0, key,
                f"must be positive integers, got {list(values)}")


def require_optimiser(n, k, devices=("cpu", "cuda")) -> None:
    """The checks every trained net's config shares: Adam's rate, its stepped schedule (increasing
    fractions of the run) and decay, the device and the thread count. ``k(name)`` names a key."""
    require(n.lr > 0, k("lr"), f"must be > 0, got {n.lr}")
    require(all(0.0 < m <= 1.0 for m in n.lr_milestones) and list(n.lr_milestones) == sorted(n.lr_milestones),
            k("lr_milestones"), f"must be increasing fractions in (0, 1], got {list(n.lr_milestones)}")
    require(0.0 < n.lr_gamma <= 1.0, k("lr_gamma"), f"must be in (0, 1], got {n.lr_gamma}")
    require(n.weight_decay >= 0, k("weight_decay"), f"must be >= 0, got {n.weight_decay}")
    require(n.device in devices, k("device"), f"must be one of {', '.join(devices)}, got {n.device!r}")
    require(n.num_threads >= 1, k("num_threads"), f"must be >= 1, got {n.num_threads}")


def dataclass_from_dict(cls, d: dict, what: str):
    """A config dataclass rebuilt from the dict a checkpoint stores (unknown keys ->
    ConfigError naming the first; lists come back as lists)."""
    from dataclasses import fields

    unknown = sorted(set(d) - {f.name for f in fields(cls)})
    if unknown:
        raise ConfigError(unknown[0], f"unknown {what} config key in checkpoint")
    return cls(**{k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in d.items()})
