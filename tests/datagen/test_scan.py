"""The baselines' training scans: labels land on the segmented object, output is seeded, only
training instances appear, and a damaged output is refused."""

import json
import shutil

import numpy as np
import pytest

from yodo.errors import ArtifactError, ConfigError

PLAIN_GEAR = "gear_train01"  # flip-symmetric: it lies on either face
TINY = ["placements_per_instance=2", "ring_distances_m=[0.6]", "ring_elevations_deg=[45.0]",
        "ring_azimuths=2", "seed=5"]


def _compose(*overrides):
    from yodo.hydra_app import compose
    from yodo.stages import STAGES

    return compose(STAGES["baseline-data"], list(overrides))


def _tiny(assets_root, out, *extra):
    return _compose("category=gear", f"assets_dir={assets_root}", f"out_dir={out}",
                    f"instances=[{PLAIN_GEAR}]", "workers=1", *TINY, *extra)


@pytest.fixture(scope="module")
def gear_scans(built_assets, tmp_path_factory):
    from yodo.datagen.scan import scan

    root, assets = built_assets["gear"]
    out = tmp_path_factory.mktemp("scans")
    manifest = scan(_tiny(root, out / "a"))
    return root, assets, out, manifest


def test_labels_reproject_onto_the_segmented_object(gear_scans):
    from scipy.spatial import Delaunay

    from yodo.baselines.crop import to_crop
    from yodo.datagen.scan import load_scans
    from yodo.observation import Intrinsics
    from yodo.perception.cloud import project, transform

    _, _, out, manifest = gear_scans
    assert manifest["keypoints"] == ["bore_bottom", "bore_top"]
    assert len(manifest["views"]) == 3 and manifest["images"] + manifest["skipped"] == 6
    assert manifest["images"] >= 5
    d = load_scans(out / "a")
    n, s = manifest["images"], manifest["crop_size"]
    assert d["gray"].shape == (n, s, s) and d["gray"].dtype == np.uint8
    assert d["depth"].dtype == np.float32 and d["mask"].shape == (n, s, s)
    K = Intrinsics(**manifest["intrinsics"])
    for i in range(n):
        # The 3D label projects to the stored pixel (pixel k centred at k), at its depth.
        uv = project(d["kp_camera"][i].astype(np.float64), K)
        assert np.allclose(uv, d["uv"][i], atol=1e-3)
        assert np.allclose(d["kp_depth"][i], d["kp_camera"][i][:, 2])
        assert np.allclose(np.linalg.norm(d["axis_camera"][i], axis=1), 1.0, atol=1e-5)
        # The top bore centre, seen from above, lies within the region the segmentation found.
        ys, xs = np.nonzero(d["mask"][i])
        hull = Delaunay(np.c_[xs, ys])
        assert hull.find_simplex(to_crop(d["uv"][i, 1], d["box"][i], s)[None])[0] >= 0
        assert d["seg_iou"][i] > 0.7
        # Every image of a placement inherits the same world labels; the lower one comes first.
        world = transform(d["world_T_camera"][i], d["kp_camera"][i].astype(np.float64))
        first = np.flatnonzero(d["placement"] == d["placement"][i])[0]
        assert np.allclose(world, transform(d["world_T_camera"][first],
                                            d["kp_camera"][first].astype(np.float64)), atol=1e-5)
        assert world[1, 2] > world[0, 2]
        assert np.allclose(world[:, :2], d["world_T_object"][i][:2, 3], atol=1e-6)
    # A plain gear lies once on each face: its object z points up, then down.
    up = {int(p): d["world_T_object"][d["placement"] == p][0][2, 2] for p in (0, 1)}
    assert up[0] > 0.99 and up[1] < -0.99
    assert [s["upside_down"] for s in manifest["shards"]] == [False, True]


def test_rest_poses_lie_on_the_table(built_assets):
    from yodo.datagen.scan import rest_pose
    from yodo.perception.cloud import transform

    for category, upside_down in (("battery", False), ("gear", False), ("gear", True)):
        entry = next(i for i in built_assets[category][1]["instances"] if i["split"] == "train")
        T = rest_pose(entry, category, (0.55, 0.01), 0.7, upside_down)
        lo, hi = np.asarray(entry["bounds_m"])
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        assert abs(transform(T, corners)[:, 2].min()) < 1e-9
        if category == "battery":  # on its side: the axis horizontal
            assert abs(T[2, 2]) < 1e-9
        else:
            assert np.isclose(T[2, 2], -1.0 if upside_down else 1.0)


def test_seeded_scans_are_deterministic_across_worker_counts(gear_scans):
    from yodo.datagen.scan import scan

    root, _, out, manifest = gear_scans
    again = scan(_tiny(root, out / "b", "workers=2"))
    assert [s["sha256"] for s in again["shards"]] == [s["sha256"] for s in manifest["shards"]]
    other = scan(_tiny(root, out / "c", "seed=6", "placements_per_instance=1"))
    assert other["shards"][0]["sha256"] != manifest["shards"][0]["sha256"]


def test_only_training_instances(gear_scans):
    root, assets, out, manifest = gear_scans
    train = {i["name"] for i in assets["instances"] if i["split"] == "train"}
    test = sorted({i["name"] for i in assets["instances"]} - train)
    assert set(manifest["instances"]) <= train and manifest["split"] == "train"
    from yodo.datagen.scan import ScanConfig, training_instances

    assert {e["name"] for _, e in training_instances(ScanConfig(assets_dir=str(root)), assets)} == train
    with pytest.raises(ConfigError, match="test instance"):
        training_instances(ScanConfig(assets_dir=str(root), instances=[test[0]]), assets)
    with pytest.raises(ConfigError, match="split"):
        _compose("category=gear", f"assets_dir={root}", f"out_dir={out}/x", "split=test")


@pytest.mark.parametrize("override,key", [
    ("ring_distances_m=[0.2]", "ring_distances_m"), ("ring_elevations_deg=[90.0]", "ring_elevations_deg"),
    ("crop_size=4", "crop_size"), ("workers=0", "workers"),
    ("placements_per_instance=0", "placements_per_instance"),
    ("object_albedo=[0.9,0.1]", "object_albedo"),
])
def test_impossible_values_are_refused(tmp_path, override, key):
    with pytest.raises(ConfigError, match=key):
        _compose("category=gear", f"assets_dir={tmp_path}", f"out_dir={tmp_path}/o", override)


def test_missing_or_corrupt_output_is_refused(gear_scans, tmp_path):
    from yodo.datagen.scan import load_scans
    from yodo.datagen.shards import write_shard

    _, _, out, manifest = gear_scans
    bad = tmp_path / "bad"
    shutil.copytree(out / "a", bad)
    shard = bad / manifest["shards"][0]["file"]
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(ArtifactError, match="sha256.*baseline_data"):
        load_scans(bad)
    with pytest.raises(ArtifactError, match="baseline_data"):
        load_scans(bad, verify_sha256=False)
    # A well-formed file whose arrays do not fit the manifest (its sha256 updated to match).
    with np.load(out / "a" / manifest["shards"][0]["file"]) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["uv"] = arrays["uv"][:, :1]
    m = json.loads((bad / "manifest.json").read_text())
    m["shards"][0]["sha256"] = write_shard(shard, arrays)
    (bad / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ArtifactError, match="'uv'.*baseline_data"):
        load_scans(bad)
    (bad / m["shards"][-1]["file"]).unlink()
    with pytest.raises(ArtifactError, match="missing shard.*baseline_data"):
        load_scans(bad)
    (bad / "manifest.json").unlink()
    with pytest.raises(ArtifactError, match="baseline_data"):
        load_scans(bad)
