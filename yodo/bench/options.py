"""`key=value` options of `yodo bench <name>`, typed by their defaults."""

from __future__ import annotations

from yodo.errors import ConfigError


def coerce(key: str, value: str, default):
    """``value`` parsed as the type of ``default`` (bool, int, float, tuple of floats or str)."""
    try:
        if isinstance(default, bool):
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return value.lower() in ("true", "1")
        if isinstance(default, tuple):
            return tuple(float(x) for x in value.strip("()[]").split(","))
        return type(default)(value)
    except ValueError:
        raise ConfigError(key, f"expected {type(default).__name__}, got {value!r}") from None


def parse(args: list[str], defaults: dict, minimum: dict | None = None,
          passthrough: dict | None = None) -> tuple[dict, dict]:
    """(options, passthrough values): known keys typed by ``defaults`` and checked against
    ``minimum``; keys of ``passthrough`` (name -> default) collected separately; others rejected."""
    opts, rest = dict(defaults), {}
    passthrough = passthrough or {}
    for arg in args:
        key, sep, value = arg.partition("=")
        if not sep:
            raise ConfigError(arg, "expected key=value")
        if key in defaults:
            opts[key] = coerce(key, value, defaults[key])
            if minimum and key in minimum and opts[key] < minimum[key]:
                raise ConfigError(key, f"out of range: {value} (must be >= {minimum[key]})")
        elif key in passthrough:
            rest[key] = coerce(key, value, passthrough[key])
        else:
            raise ConfigError(key, f"unknown option; known: {', '.join([*defaults, *passthrough])}")
    return opts, rest


def bench_assets(given: str, tmp: str):
    """The folder holding gear/ and battery/ asset builds: ``given``, or both built into ``tmp``
    with the default splits (about 10 s)."""
    from pathlib import Path

    if given:
        return Path(given)
    from yodo.assets.build import build
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    for category in ("gear", "battery"):
        build(compose(STAGES["assets"], [f"category={category}", f"out_dir={Path(tmp) / category}"]))
    return Path(tmp)
