"""The train-nunocs stage config: profiles compose, bad keys and values name the key."""

import pytest

from tests.conftest import run_yodo
from tests.nunocs.conftest import compose_train
from yodo.errors import ConfigError


def test_profiles_compose():
    paper = compose_train("nunocs=paper").nunocs
    assert paper.point_widths == [64, 128, 1024] and paper.head_widths == [512, 256, 128]
    assert (paper.num_samples, paper.epochs, paper.batch_size, paper.points) == (100000, 100, 50, 1024)
    assert paper.lr == 0.01 and paper.lr_milestones == [0.5, 0.8] and paper.bins == 100
    assert paper.device == "cuda"
    cfg = compose_train()
    assert cfg.nunocs.profile == "cpu" and cfg.nunocs.device == "cpu" and cfg.category.name == "gear"
    assert cfg.data_dir == "results/nunocs/gear/data_train" and cfg.out_dir == "results/nunocs/gear"
    assert cfg.assets_dir == "results/assets/gear" and cfg.nunocs.points == 512
    smoke = compose_train("category=battery", "nunocs=smoke")
    assert smoke.nunocs.epochs <= 3 and smoke.out_dir == "results/nunocs/battery"
    for o in ("nunocs.head=regression", "nunocs.symmetric_loss=false"):
        compose_train("nunocs=smoke", o)


@pytest.mark.parametrize("override,key", [
    ("nunocs.epochs=-1", "nunocs.epochs"),
    ("nunocs.head=mlp", "nunocs.head"),
    ("nunocs.bins=1", "nunocs.bins"),
    ("nunocs.device=tpu", "nunocs.device"),
    ("nunocs.point_widths=[32,0]", "nunocs.point_widths"),
    ("nunocs.lr_milestones=[0.8,0.5]", "nunocs.lr_milestones"),
    ("nunocs.epochs=abc", "nunocs.epochs"),
    ("nunocs.no_such_key=1", "no_such_key"),
    ("category=spoon", "category"),
    ("nunocs=huge", "nunocs=huge"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ConfigError) as e:
        compose_train(override)
    assert key in str(e.value)


def test_cli_trains_a_smoke_model(tmp_path):
    from tests.nunocs import synth

    data = synth.write_dataset(tmp_path / "data", 30, 15, n_points=64)
    out = tmp_path / "out"
    r = run_yodo("train-nunocs", "category=gear", "nunocs=smoke", f"data_dir={data}", f"assets_dir={data / 'assets'}", f"out_dir={out}",
                 "nunocs.epochs=1", "nunocs.num_threads=1", f"hydra.run.dir={out}/.hydra_run")
    assert r.returncode == 0, r.stderr
    assert (out / "model.pt").is_file() and (out / "train_log.json").is_file()
    assert "epoch   1/1" in r.stderr and "samples/s" in r.stderr


def test_cli_bad_value_is_one_line(tmp_path, capsys):
    from yodo.cli import main

    assert main(["train-nunocs", "nunocs.epochs=-1", f"out_dir={tmp_path / 'bad'}"]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "nunocs.epochs" in lines[0] and "Traceback" not in lines[0]
    assert not (tmp_path / "bad").exists()
