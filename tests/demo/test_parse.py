import json
import shutil

import numpy as np
import pytest

from yodo.demo.parse import ParseDemoConfig, parse
from yodo.demo.video import DemoVideo
from yodo.errors import YodoError


def _copy(src, dst, *, truth=False):
    dst.mkdir(parents=True)
    shutil.copy(src / "video.npz", dst / "video.npz")
    if truth:
        shutil.copy(src / "ground_truth.npz", dst / "ground_truth.npz")
    return dst


def _first_frames(demo_dir, n):
    """The recorded video cut to its first n frames: an error test needs no more, and writing
    the whole video again costs seconds."""
    video = DemoVideo.load(demo_dir / "video.npz")
    for name in ("gray", "depth", "t"):
        setattr(video, name, getattr(video, name)[:n])
    return video


def _cfg(demo, nunocs, assets):
    return ParseDemoConfig(demo_dir=str(demo), nunocs_dir=str(nunocs), assets_dir=str(assets))


@pytest.fixture(scope="module")
def parsed_demo(gear_demo_dir, gear_nunocs_dir, assets_dir, tmp_path_factory):
    """The recorded gear demo parsed with its ground truth deleted (not even beside it)."""
    demo = _copy(gear_demo_dir, tmp_path_factory.mktemp("parse") / "demo")
    summary = parse(_cfg(demo, gear_nunocs_dir, assets_dir))
    return demo, summary


def test_the_parse_runs_without_the_ground_truth_and_recovers_the_sub_goals(
        parsed_demo, gear_demo_dir, assets_dir):
    from yodo.sim.demonstrator.score import ScoreDemoConfig, score

    demo, summary = parsed_demo
    assert not (demo / "ground_truth.npz").exists()
    assert {p.name for p in demo.iterdir()} >= {"parsed.npz", "parsed.json", "parse.png"}
    assert summary["frames_per_s"] >= 10
    shutil.copy(gear_demo_dir / "ground_truth.npz", demo / "ground_truth.npz")
    m = score(ScoreDemoConfig(demo_dir=str(demo), assets_dir=str(assets_dir),
                              out=str(demo / "parse_metrics.json")))
    assert m["demo_success"] and m["frames_lost"] == 0 and m["n_subgoals"] >= 5
    assert m["pos_err_mm_median"] <= 1.0 and m["rot_err_deg_median"] <= 1.0
    assert m["pos_err_mm_max"] <= 3.0 and m["rot_err_deg_max"] <= 3.0
    assert abs(m["keypose_distance_m"] - 0.05) <= 0.005
    # The anchors (contact centroids) where the true poses put them, to a millimetre or two.
    assert m["anchor_err_mm_median"] < 1.0 and m["anchor_err_mm_max"] < 3.0
    assert json.loads((demo / "parse_metrics.json").read_text()) == m


def test_the_parsed_trajectory_holds_what_catbc_needs(parsed_demo):
    demo, summary = parsed_demo
    with np.load(demo / "parsed.npz") as z:
        sub, frames, key = z["subgoals"], z["subgoal_frames"], int(z["keypose_frame"])
        anchors, shape = z["anchors_nunocs"], z["shape_nunocs"]
    assert frames[0] == key == summary["keypose_frame"] and len(sub) == len(frames) == len(anchors)
    assert np.all((anchors >= -1e-6) & (anchors <= 1 + 1e-6)) and shape.shape[1] == 3
    # 2 mm / 2 deg apart (the gear is symmetric about its axis), the last pose kept.
    steps = np.linalg.norm(np.diff(sub[:, :3, 3], axis=0), axis=1) * 1e3
    tilts = np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", sub[1:, :3, 2], sub[:-1, :3, 2]), -1, 1)))
    assert np.all((steps[:-1] >= 2.0 - 1e-9) | (tilts[:-1] >= 2.0 - 1e-9))


def test_a_first_frame_without_the_object_is_an_error(gear_demo_dir, gear_nunocs_dir, assets_dir,
                                                       tmp_path):
    video = _first_frames(gear_demo_dir, 3)
    video.depth[0] = video.background  # nothing but the cell
    demo = tmp_path / "demo"
    video.save(demo / "video.npz")
    with pytest.raises(YodoError, match="first frame shows no object"):
        parse(_cfg(demo, gear_nunocs_dir, assets_dir))
    assert [p.name for p in demo.iterdir()] == ["video.npz"]


def test_a_lost_track_is_an_error_naming_the_frame_and_writes_nothing(
        gear_demo_dir, gear_nunocs_dir, assets_dir, tmp_path):
    video = _first_frames(gear_demo_dir, 50)
    video.depth[40:] = video.background  # the object vanishes from frame 40 on
    video.gray[40:] = video.gray[0]
    demo = tmp_path / "demo"
    video.save(demo / "video.npz")
    with pytest.raises(YodoError, match=r"lost the demo object at frame \d+ .*no parse written"):
        parse(_cfg(demo, gear_nunocs_dir, assets_dir))
    assert [p.name for p in demo.iterdir()] == ["video.npz"]


def test_a_test_instance_as_demo_object_is_refused(gear_demo_dir, gear_nunocs_dir, assets_dir,
                                                    tmp_path):
    video = _first_frames(gear_demo_dir, 3)
    video.meta["object"] = "gear1"
    video.save(tmp_path / "video.npz")
    with pytest.raises(YodoError, match="test instance"):
        parse(_cfg(tmp_path, gear_nunocs_dir, assets_dir))


def test_the_same_video_parses_the_same_every_time(gear_demo_dir, gear_nunocs_dir, assets_dir,
                                                    tmp_path):
    from tests.conftest import run_yodo

    arrays = []
    for k in range(2):
        demo = _copy(gear_demo_dir, tmp_path / f"run{k}")
        r = run_yodo("parse-demo", f"demo_dir={demo}", f"nunocs_dir={gear_nunocs_dir}",
                     f"assets_dir={assets_dir}")
        assert r.returncode == 0, r.stderr[-2000:]
        with np.load(demo / "parsed.npz") as z:
            arrays.append({k: z[k] for k in z.files})
    assert all(np.array_equal(arrays[0][k], arrays[1][k]) for k in arrays[0])


def test_a_track_that_ends_off_the_object_is_mended_back_from_where_the_end_finds_it(
        gear_parsed_demo, assets_dir):
    """The parse's own track of the gear demo, its last 30 frames pushed 3 mm and 6 degrees off
    (a tracker led away by the hand) and not model-refined: from the object's pose in the last
    frame, the model follows it back through them to where the track was good, and no further."""
    from scipy.spatial.transform import Rotation

    from yodo.demo.parse import ModelFit, RefineConfig, back_from_the_end, load_models

    video = DemoVideo.load(gear_parsed_demo / "video.npz")
    good = np.load(gear_parsed_demo / "parsed.npz")["world_T_object"]
    models = load_models(assets_dir, video.meta)
    cfg, seg = RefineConfig(), ParseDemoConfig(demo_dir=str(gear_parsed_demo)).segmentation
    fit = ModelFit(models, cfg, seed=0)
    n = len(good)
    off = np.eye(4)
    off[:3, :3] = Rotation.from_rotvec([np.radians(6.0), 0.0, 0.0]).as_matrix()
    off[:3, 3] = [0.003, 0.0, 0.0]
    drifted, taken = good.copy(), np.ones(n, bool)
    drifted[n - 30:] = drifted[n - 30:] @ off
    taken[n - 30:] = False
    mended, info = back_from_the_end(video, drifted, taken, good[-1], fit, cfg, seg,
                                     symmetric_axis=True)
    assert not info["end_agreed"] and 25 <= info["from_end"] <= 30 and info["bridged"] == 0
    moved = np.linalg.norm(mended[:, :3, 3] - good[:, :3, 3], axis=1)
    tilt = np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", mended[:, :3, 2], good[:, :3, 2]), -1, 1)))
    assert moved[n - 30:].max() < 0.5e-3 and tilt[n - 30:].max() < 0.5
    np.testing.assert_array_equal(mended[:n - 30], good[:n - 30])
    # A track that ends where the last frame finds the object is left as it is.
    same, info = back_from_the_end(video, good, taken, good[-1], fit, cfg, seg, symmetric_axis=True)
    assert info["end_agreed"] and np.array_equal(same, good)
