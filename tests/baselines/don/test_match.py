import json

import numpy as np
import pytest

from yodo.baselines.don.configuration_don import DonNetConfig, TrainDonConfig
from yodo.baselines.don.match import (DonKeypoints, KeypointNoDepth, KeypointReference, describe,
                                      load_model, load_reference)
from yodo.baselines.don.modeling_don import DescriptorNet
from yodo.baselines.don.train import checkpoint_bytes
from yodo.errors import ArtifactError, YodoError
from yodo.observation import Frame, Intrinsics
from yodo.sim.tasks.base import FAILURE_REASONS

NET = DonNetConfig(widths=[4, 8, 8])
META = dict(crop_size=32, config=dict(crop_margin=0.25, crop_min_side_px=24.0))
K = Intrinsics(700.0, 700.0, 63.5, 47.5, 128, 96)


@pytest.fixture
def checkpoint(tmp_path):
    def write(category="gear"):
        cfg = TrainDonConfig(don_net=NET, data_dir="-", assets_dir="-", out_dir="-")
        cfg.category.name = category
        path = tmp_path / f"{category}.pt"
        path.write_bytes(checkpoint_bytes(DescriptorNet(NET).eval(), cfg, META, {}))
        return path
    return write


def _frame(depth_on_object=0.78):
    depth = np.full((96, 128), 0.8, np.float32)
    mask = np.zeros((96, 128), bool)
    mask[40:60, 50:80] = True
    depth[mask] = depth_on_object
    T = np.eye(4)
    T[:3, 3] = (0.5, 0.0, 0.9)
    gray = (np.indices((96, 128)).sum(0) % 200).astype(np.uint8)
    return Frame(gray, depth, np.zeros((96, 128), np.int32), K, T, 0.0), mask


def _reference(model, frame, mask, pixels, offsets=(0.0, 0.0), category="gear", task="gear_insertion"):
    d = describe(model, frame, mask)
    idx = [int(np.argmin(np.linalg.norm(d.pixels - p, axis=1) + 1e6 * ~d.on_object)) for p in pixels]
    return KeypointReference(category, task, ("bore_bottom", "bore_top"), d.desc[idx],
                             np.asarray(offsets, float), d.pixels[idx])


def test_a_descriptor_model_of_another_category_is_refused_in_one_line(checkpoint):
    path = checkpoint("gear")
    assert load_model(path, category="gear").category == "gear"
    with pytest.raises(YodoError, match="descriptor model .* is of category 'gear', not 'battery'"):
        load_model(path, category="battery")


def test_a_missing_or_corrupt_checkpoint_or_keypoints_file_names_its_rule(tmp_path, checkpoint):
    with pytest.raises(ArtifactError, match="train_don"):
        load_model(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ArtifactError, match="corrupt checkpoint.*train_don"):
        load_model(bad)
    with pytest.raises(ArtifactError, match="don_keypoints"):
        load_reference(tmp_path / "none.json")
    half = tmp_path / "half.json"
    half.write_text('{"format": "yodo-don-keypoints", "names": ["a"]')
    with pytest.raises(ArtifactError, match="corrupt DON keypoints.*don_keypoints"):
        load_reference(half)


def test_keypoints_of_another_task_or_category_are_refused(tmp_path, checkpoint):
    model = load_model(checkpoint("gear"))
    frame, mask = _frame()
    path = tmp_path / "kp.json"
    path.write_text(json.dumps(_reference(model, frame, mask, [(55, 45), (70, 50)]).to_json()))
    assert load_reference(path, category="gear", task="gear_insertion", descriptor_dim=3).names == (
        "bore_bottom", "bore_top")
    with pytest.raises(YodoError, match="category 'gear', not 'battery'"):
        load_reference(path, category="battery")
    with pytest.raises(YodoError, match="task 'gear_insertion', not 'battery_standing'"):
        load_reference(path, task="battery_standing")
    with pytest.raises(YodoError, match="3-D descriptors"):
        load_reference(path, descriptor_dim=8)


def test_the_demo_keypoints_are_found_again_in_the_same_frame_and_lifted_with_their_offset(checkpoint):
    model = load_model(checkpoint("gear"))
    frame, mask = _frame()
    ref = _reference(model, frame, mask, [(55, 45), (70, 50)], offsets=(0.0, 0.01))
    det = DonKeypoints(model, ref).detect(frame, mask)
    # The same image: each keypoint's nearest descriptor is its own pixel (or one that looks the same).
    d = describe(model, frame, mask)
    got = [d.desc[np.argmin(np.linalg.norm(d.pixels - uv, axis=1))] for uv in det.uv]
    assert np.allclose(got, ref.descriptors, atol=1e-9)
    assert np.allclose(det.points_camera[:, 2], [0.78, 0.79])
    assert np.allclose(det.points_world, det.points_camera + frame.world_T_camera[:3, 3])
    assert det.axes_world is None


def test_a_match_on_a_pixel_without_depth_is_a_recorded_failure_reason_not_a_crash(checkpoint):
    model = load_model(checkpoint("gear"))
    frame, mask = _frame()
    ref = _reference(model, frame, mask, [(55, 45), (70, 50)])
    holed, _ = _frame(depth_on_object=0.0)  # the segment's pixels have lost their depth
    with pytest.raises(KeypointNoDepth, match="has no depth") as e:
        DonKeypoints(model, ref).detect(holed, mask)
    assert e.value.failure_reason in FAILURE_REASONS
