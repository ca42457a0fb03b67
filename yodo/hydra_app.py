"""Run a stage as a Hydra app (version_base 1.3) with one-line errors.

The config is composed twice: first with the compose API, to turn any composition or validation
error into a single readable line that names the key; then through ``hydra.main``, so the run
directory, job logging and config snapshot are Hydra's own (rules pin ``hydra.run.dir`` inside
their output).
"""

from __future__ import annotations

import logging
import os
import re
import sys
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException, MissingConfigException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from yodo.errors import ConfigError, YodoError
from yodo.io import beside
from yodo.stages import Stage, resolve

log = logging.getLogger("yodo")


def conf_dir() -> Path:
    env = os.environ.get("YODO_CONF_DIR")
    path = Path(env) if env else Path(__file__).resolve().parents[1] / "conf"
    if not path.is_dir():
        raise YodoError(f"config directory {path} not found (set YODO_CONF_DIR)")
    return path


def _register(stage: Stage) -> None:
    if not OmegaConf.has_resolver("yodo.if"):
        OmegaConf.register_new_resolver("yodo.if", lambda cond, a, b="": a if cond else b)
    if not OmegaConf.has_resolver("yodo.beside"):
        OmegaConf.register_new_resolver("yodo.beside", beside)
    ConfigStore.instance().store(name=f"{stage.config_name}_schema", node=resolve(stage.schema))


def _group_options(group: str) -> list[str]:
    d = conf_dir() / group
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else []


def _one_line(e: BaseException) -> str:
    """The most specific message in an exception chain, as one line naming the key."""
    chain = []
    while e is not None:
        chain.append(e)
        e = e.__cause__ or e.__context__
    for exc in chain:
        if isinstance(exc, MissingConfigException) or "Could not find" in str(exc):
            m = re.search(r"Could not find '([^/']+)/([^']+)'", str(exc))
            if m:
                group, option = m.groups()
                known = ", ".join(_group_options(group))
                if group == "category":
                    return f"{group}={option}: unknown category; known categories: {known}"
                return f"{group}={option}: unknown option; known: {known}"
    for exc in chain:
        if isinstance(exc, OmegaConfBaseException):
            key = getattr(exc, "full_key", None)
            msg = str(exc).strip().splitlines()[0]
            if "not in struct" in str(exc) or "Key '" in msg and "not in" in msg:
                return f"{key or msg}: unknown config key"
            return f"{key}: {msg}" if key else msg
    text = " ".join(str(chain[0]).split())
    return re.sub(r"\s*Set the environment variable HYDRA_FULL_ERROR=1.*", "", text)


# Hydra's command-line flags that take the next argument as their value.
_FLAGS_WITH_VALUE = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name",
                     "-cn", "--config-dir", "-cd", "--experimental-rerun"}


def _config_overrides(args: list[str]) -> list[str]:
    """The overrides of the stage's own config: without Hydra's flags, their values and
    ``hydra.*`` keys."""
    out, value_next = [], False
    for arg in args:
        if value_next:
            value_next = False
        elif arg in _FLAGS_WITH_VALUE:
            value_next = True
        elif not arg.startswith("-") and not arg.lstrip("+~").startswith("hydra."):
            out.append(arg)
    return out


def compose(stage: Stage, overrides: list[str]):
    """Compose, type-check and range-check a stage's config; return the dataclass instance."""
    _register(stage)
    plain = _config_overrides(overrides)
    GlobalHydra.instance().clear()
    try:
        with hydra.initialize_config_dir(version_base="1.3", config_dir=str(conf_dir()), job_name=stage.name):
            cfg = hydra.compose(config_name=stage.config_name, overrides=plain)
        obj = OmegaConf.to_object(cfg)
    except (HydraException, OmegaConfBaseException, ValueError, TypeError) as e:
        raise ConfigError("", _one_line(e)) from e
    finally:
        GlobalHydra.instance().clear()
    resolve(stage.validate)(obj)
    return obj


def check_overrides(stage: Stage, overrides: list[str]) -> None:
    """Compose a stage's config with overrides, its required values left unset: unknown keys and
    values of the wrong type are a ConfigError; ranges are the stage's validate, at its run."""
    _register(stage)
    GlobalHydra.instance().clear()
    try:
        with hydra.initialize_config_dir(version_base="1.3", config_dir=str(conf_dir()), job_name=stage.name):
            hydra.compose(config_name=stage.config_name, overrides=list(overrides))
    except (HydraException, OmegaConfBaseException, ValueError, TypeError) as e:
        raise ConfigError("", _one_line(e)) from e
    finally:
        GlobalHydra.instance().clear()


def run_stage(stage: Stage, overrides: list[str]) -> int:
    try:
        compose(stage, overrides)
    except YodoError as e:
        print(f"yodo {stage.name}: error: {e}", file=sys.stderr)
        return e.exit_code

    @hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name=stage.config_name)
    def app(cfg) -> None:
        try:
            obj = OmegaConf.to_object(cfg)
            resolve(stage.validate)(obj)
            resolve(stage.run)(obj)
        except YodoError as e:
            print(f"yodo {stage.name}: error: {e}", file=sys.stderr)
            raise SystemExit(e.exit_code) from None

    argv = sys.argv
    sys.argv = [f"yodo-{stage.name}", *overrides]
    try:
        app()
    except SystemExit as e:
        return int(e.code or 0)
    finally:
        sys.argv = argv
    return 0
