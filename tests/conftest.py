"""Shared fixtures: each category's assets are built once per test session, in a temp folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def compose_assets(*overrides: str):
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    return compose(STAGES["assets"], list(overrides))


@pytest.fixture(scope="session")
def built_assets(tmp_path_factory) -> dict[str, tuple[Path, dict]]:
    """{category: (manifest_dir, manifest)} for the default gear and battery splits."""
    from yodo.assets.build import build

    out = {}
    for category in ("gear", "battery"):
        root = tmp_path_factory.mktemp(f"assets_{category}")
        build(compose_assets(f"category={category}", f"out_dir={root}"))
        out[category] = (root, json.loads((root / "manifest.json").read_text()))
    return out


def run_yodo(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run the installed CLI as a user would."""
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "yodo.cli", *args], cwd=cwd or REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)
