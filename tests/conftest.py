"""Shared fixtures: each category's assets are built once per test session, in a temp folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _keep_all_cores():
    """A benchmark run in-process pins the process to one core (yodo.cores), and every later
    subprocess would inherit it: the smoke DAG, after tests/bench, ran its two jobs on one core
    at half speed. So each test gives the process back the cores it had."""
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    yield
    if cores is not None and os.sched_getaffinity(0) != cores:
        os.sched_setaffinity(0, cores)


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


@pytest.fixture(scope="session")
def assets_dir(built_assets, tmp_path_factory) -> Path:
    """One folder with gear/ and battery/ (links to the session's builds), as stages take it."""
    root = tmp_path_factory.mktemp("assets_dir")
    for category, (manifest_dir, _) in built_assets.items():
        (root / category).symlink_to(manifest_dir)
    return root


@pytest.fixture(scope="session")
def record_in_cell(assets_dir):
    """record_in_cell(task, seed, **options): one whole oracle episode recorded in the cell."""
    from yodo.sim.oracle_stage import make_env
    from yodo.sim.recording import record_oracle_episode

    def record(task: str, seed: int, **options):
        env = make_env(task, assets_dir=str(assets_dir))
        try:
            return record_oracle_episode(env, seed=seed, options=options)
        finally:
            env.close()

    return record


@pytest.fixture(scope="session")
def gear_recording(record_in_cell):
    """One whole oracle gear-insertion episode recorded in the cell (about 7 s)."""
    return record_in_cell("gear_insertion", 2, instance="gear2", clearance_mm=0.5)


@pytest.fixture(scope="session")
def gear_nunocs_dir(assets_dir, tmp_path_factory) -> Path:
    """A gear NUNOCS model at the smoke profile (60 samples; about 15 s), as <dir>/gear/model.pt."""
    root = tmp_path_factory.mktemp("nunocs")
    data, out = root / "gear" / "data_train", root / "gear"
    for args in (["datagen", "category=gear", "split=train", f"assets_dir={assets_dir / 'gear'}",
                  f"out_dir={data}", "samples=60", "seed=0", "workers=1",
                  f"hydra.run.dir={root}/.hydra_run_datagen"],
                 ["train-nunocs", "category=gear", "nunocs=smoke", "seed=0", f"data_dir={data}",
                  f"assets_dir={assets_dir / 'gear'}", f"out_dir={out}", "progress=false",
                  f"hydra.run.dir={out}/.hydra_run_train"]):
        r = run_yodo(*args)
        assert r.returncode == 0, r.stderr[-2000:]
    return root


@pytest.fixture(scope="session")
def gear_demo_dir(assets_dir, tmp_path_factory) -> Path:
    """One human top-down gear demonstration recorded in the cell (about 15 s)."""
    from yodo.sim.demonstrator.record import RecordDemoConfig, record

    out = tmp_path_factory.mktemp("demo") / "gear_insertion" / "human_naive"
    record(RecordDemoConfig(task="gear_insertion", strategy="human_naive", seed=0,
                            assets_dir=str(assets_dir), out_dir=str(out)))
    return out


@pytest.fixture(scope="session")
def gear_parsed_demo(gear_demo_dir, gear_nunocs_dir, assets_dir, tmp_path_factory) -> Path:
    """The gear demo parsed (parsed.npz beside its video; about 10 s)."""
    import shutil

    from yodo.demo.parse import ParseDemoConfig, parse

    out = tmp_path_factory.mktemp("parsed") / "gear_insertion" / "human_naive"
    out.mkdir(parents=True)
    shutil.copy(gear_demo_dir / "video.npz", out / "video.npz")
    parse(ParseDemoConfig(demo_dir=str(out), nunocs_dir=str(gear_nunocs_dir),
                          assets_dir=str(assets_dir)))
    return out
