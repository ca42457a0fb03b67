"""Synthetic NUNOCS data: labels are consistent, shards round-trip, output is seeded."""

import json

import numpy as np
import pytest

from yodo.datagen.shards import pack, write_shard
from yodo.errors import ConfigError


def _compose(*overrides):
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    return compose(STAGES["datagen"], list(overrides))


@pytest.fixture(scope="module")
def gear_data(built_assets, tmp_path_factory):
    from yodo.datagen.stage import generate

    root, _ = built_assets["gear"]
    out = tmp_path_factory.mktemp("datagen")
    cfg = _compose("category=gear", f"assets_dir={root}", f"out_dir={out}/a", "samples=12", "shard_size=5",
                   "workers=2", "seed=3")
    return cfg, generate(cfg), out


def test_labels_reproject_onto_the_observed_cloud(gear_data):
    cfg, manifest, out = gear_data
    assert [s["samples"] for s in manifest["shards"]] == [5, 5, 2]
    with np.load(out / "a" / manifest["shards"][0]["file"]) as z:
        pts, lab, T, ext, scale = z["points"], z["nunocs"], z["camera_T_nunocs"], z["extents"], z["scale"]
        mask = np.unpackbits(z["mask_packed"][0])[: 480 * 640].reshape(480, 640)
    assert pts.shape == (5, cfg.points_per_sample, 3) and lab.min() >= 0 and lab.max() <= 1
    assert np.allclose(scale[:, 0], 1.0) and np.allclose(scale, ext / ext[:, :1])
    # Labels are the object-frame coordinates of the observed points: mapping them back through
    # the pose lands on the cloud (up to clipping of depth noise at the box faces).
    back = ((lab - 0.5) * ext[:, None, :]) @ np.transpose(T[:, :3, :3], (0, 2, 1)) + T[:, None, :3, 3]
    assert np.median(np.linalg.norm(back - pts, axis=2)) < 1e-4
    assert mask.sum() >= cfg.min_points
    # Radial scaling keeps the symmetry: the box is as wide as deep, up to where the teeth fall.
    assert np.allclose(ext[:, 0], ext[:, 1], rtol=0.03)


def test_training_data_uses_only_training_instances(gear_data, built_assets):
    _, manifest, _ = gear_data
    _, assets = built_assets["gear"]
    train = {i["name"] for i in assets["instances"] if i["split"] == "train"}
    assert set(manifest["instances"]) == train
    # the category's rotations only: whether an instance also has the flip stays with the assets
    assert manifest["symmetry"] == {"type": "rotation_z", "axis": [0.0, 0.0, 1.0], "step_deg": 5.0, "order": 72}


def test_seeded_generation_is_deterministic_across_worker_counts(gear_data):
    from yodo.datagen.stage import generate

    cfg, manifest, out = gear_data
    again = generate(_compose("category=gear", f"assets_dir={cfg.assets_dir}", f"out_dir={out}/b",
                              "samples=12", "shard_size=5", "workers=1", "seed=3"))
    assert [s["sha256"] for s in again["shards"]] == [s["sha256"] for s in manifest["shards"]]
    other = generate(_compose("category=gear", f"assets_dir={cfg.assets_dir}", f"out_dir={out}/c",
                              "samples=5", "shard_size=5", "workers=1", "seed=4"))
    assert other["shards"][0]["sha256"] != manifest["shards"][0]["sha256"]


def test_shard_round_trip(tmp_path):
    from yodo.datagen.drop_scene import Sample

    rng = np.random.default_rng(0)
    samples = [Sample(points=rng.normal(size=(16, 3)).astype(np.float32), nunocs=rng.random((16, 3)).astype(np.float32),
                      scale=np.array([1, 1, 0.5], np.float32), camera_T_nunocs=np.eye(4, dtype=np.float32),
                      extents=np.array([0.04, 0.04, 0.02], np.float32), instance=i, n_valid=100 + i,
                      missing_rate=0.1, mask=rng.random((6, 8)) > 0.5) for i in range(3)]
    arrays = pack(samples)
    write_shard(tmp_path / "s.npz", arrays)
    with np.load(tmp_path / "s.npz") as z:
        for k, v in arrays.items():
            assert np.array_equal(z[k], v), k
        assert np.array_equal(np.unpackbits(z["mask_packed"][1])[:48].reshape(6, 8), samples[1].mask)


@pytest.mark.parametrize("override,key", [("samples=0", "samples"), ("split=val", "split"),
                                          ("missing_rate_max=1.5", "missing_rate_max"),
                                          ("scale_radial=[1.2,0.9]", "scale_radial"),
                                          ("camera.fx=-1", "camera.fx")])
def test_bad_config_names_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        _compose("category=gear", "assets_dir=x", "out_dir=y", override)


def test_missing_assets_say_which_rule(tmp_path):
    from yodo.datagen.stage import generate
    from yodo.errors import ArtifactError

    with pytest.raises(ArtifactError, match="rule 'assets'"):
        generate(_compose("category=gear", f"assets_dir={tmp_path}/none", f"out_dir={tmp_path}/o", "samples=2"))
    assert not (tmp_path / "o" / "manifest.json").exists()
