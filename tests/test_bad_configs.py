"""Bad input, every stage's and the pipeline config's: each case is one ConfigError line that
names the key (the CLI prints it as ``yodo <stage>: error: <key>: ...`` with no traceback,
tests/test_cli.py; the Snakefile as ``yodo: pipeline config: <key>: ...``)."""

import copy

import pytest
import yaml

from tests.conftest import REPO
from yodo.errors import ConfigError
from yodo.hydra_app import compose
from yodo.pipeline_config import check
from yodo.stages import STAGES

TRIAL = ["method=ours", "task=gear_insertion", "tolerance_mm=0.5", "instance=gear1", "out=x", "demo=d"]
STAGE_CASES = [  # (stage, overrides, the key the line starts with)
    ("datagen", ["category=gear", "samples=-1"], "samples"),
    ("datagen", ["category=gear", "samples=abc"], "samples"),
    ("datagen", ["category=gear", "nope=1"], "nope"),
    ("datagen", ["category=spoon"], "category"),
    ("train-nunocs", ["category=gear", "nunocs.epochs=0"], "nunocs.epochs"),
    ("train-nunocs", ["category=gear", "nunocs.head=bogus"], "nunocs.head"),
    ("train-nunocs", ["category=gear", "nunocs=bogus"], "nunocs"),
    ("eval-nunocs", ["category=gear", "samples=0"], "samples"),
    ("oracle", ["task=pour_tea"], "task"),
    ("oracle", ["task=gear_insertion", "tolerance_mm=abc"], "tolerance_mm"),
    ("oracle", ["task=gear_insertion"], "tolerance_mm"),
    ("oracle", ["task=battery_standing", "tolerance_mm=0.5"], "tolerance_mm"),
    ("oracle", ["task=gear_insertion", "tolerance_mm=0.5", "episodes=0"], "episodes"),
    ("record-demo", ["task=gear_insertion", "strategy=juggling"], "strategy"),
    ("record-demo", ["task=gear_insertion", "strategy=human_naive", "object=gear1"], "object"),
    ("parse-demo", ["demo_dir=x", "anchor=nowhere"], "anchor"),
    ("parse-demo", ["demo_dir=x", "keypose_distance_m=-1"], "keypose_distance_m"),
    ("trials", [*TRIAL[1:], "method=magic"], "method"),
    ("trials", [*TRIAL, "task=pour"], "task"),
    ("trials", [*TRIAL, "trials=0"], "trials"),
    ("trials", [*TRIAL, "instances=[gear1]"], "instances"),
    ("trials", [*TRIAL, "fault.one_in=-2"], "fault.one_in"),
    ("trials", [*TRIAL, "disturbance.angle_deg=[5,1]"], "disturbance.angle_deg"),
    ("trials", [*TRIAL, "camera.depth_noise_sigma_m=-1"], "camera.depth_noise_sigma_m"),
    ("trials", [*TRIAL, "study_kind=survey"], "study_kind"),
    ("baseline-data", ["category=gear", "placements_per_instance=0"], "placements_per_instance"),
    ("train-kpam", ["category=gear", "variant=kpam3"], "variant"),
    ("train-don", ["category=gear", "don_net.descriptor_dim=0"], "don_net.descriptor_dim"),
    ("runtimes", ["benchmarks_dir=x", "bogus=2"], "bogus"),
]


def _one_line(e: ConfigError, key: str) -> None:
    text = str(e)
    assert "\n" not in text.strip() and text.startswith(f"{key}") and "Traceback" not in text, text


@pytest.mark.parametrize("stage,overrides,key", STAGE_CASES,
                         ids=[f"{s}:{o[-1]}" for s, o, _ in STAGE_CASES])
def test_a_bad_stage_config_is_one_line_naming_the_key(stage, overrides, key):
    with pytest.raises(ConfigError) as e:
        compose(STAGES[stage], overrides)
    _one_line(e.value, key)


def _study(c):
    return c["studies"][0]


PIPELINE_CASES = [  # (what to break in conf/pipeline/default.yaml, the key)
    (lambda c: c.__setitem__("categories", ["spoon"]), "categories[0]"),
    (lambda c: c.__setitem__("seed", "zero"), "seed"),
    (lambda c: c.__setitem__("bogus", 1), "config"),
    (lambda c: c["trials"]["settings"][0].__setitem__("methods", ["magic"]), "trials.settings[0].methods[0]"),
    (lambda c: c["trials"]["settings"][0].__setitem__("task", "pour"), "trials.settings[0].task"),
    (lambda c: c["trials"]["settings"][0].__setitem__("tolerance_mm", "abc"), "trials.settings[0].tolerance_mm"),
    (lambda c: c["trials"].__setitem__("trials_per_setting", 0), "trials.trials_per_setting"),
    (lambda c: c["demos"][0].__setitem__("strategy", "juggle"), "demos[0].strategy"),
    (lambda c: _study(c).__setitem__("kind", "survey"), "studies[0].kind"),
    (lambda c: _study(c).__setitem__("bogus_stage", ["x=1"]), "studies[0]"),  # an unknown stage
    (lambda c: _study(c).__setitem__("trials", ["camera.depth_nois_sigma_m=0.1"]), "studies[0] (demo_human_pivot).trials"),
    (lambda c: _study(c).__setitem__("parse", ["keypose_distance_m=abc"]), "studies[0] (demo_human_pivot).parse"),
    (lambda c: _study(c).__setitem__("nunocs", ["nunocs.hed=regression"]), "studies[0] (demo_human_pivot).nunocs"),
    (lambda c: _study(c).__setitem__("record", ["clearance_mn=0.1"]), "studies[0] (demo_human_pivot).record"),
    (lambda c: _study(c).__setitem__("trials", ["policy.hold_slip_degs=3"]), "studies[0] (demo_human_pivot).trials"),
    (lambda c: _study(c).__setitem__("trials", ["no spaces=1"]), "studies[0].trials[0]"),
]


@pytest.fixture(scope="module")
def default_config():
    return yaml.safe_load((REPO / "conf" / "pipeline" / "default.yaml").read_text())


@pytest.mark.parametrize("breaks,key", PIPELINE_CASES, ids=[k for _, k in PIPELINE_CASES])
def test_a_bad_pipeline_config_is_one_line_naming_the_key(default_config, breaks, key):
    schema = REPO / "workflow" / "schemas" / "config.schema.yaml"
    check(default_config, schema)  # the shipped config is fine
    config = copy.deepcopy(default_config)
    breaks(config)
    with pytest.raises(ConfigError) as e:
        check(config, schema)
    _one_line(e.value, key)
