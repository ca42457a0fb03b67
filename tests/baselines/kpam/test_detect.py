import numpy as np
import pytest

from yodo.baselines.crop import crop_box, take, to_crop, to_image
from yodo.baselines.kpam.configuration_kpam import KpamNetConfig, TrainKpamConfig
from yodo.baselines.kpam.detect import detect, load_model
from yodo.baselines.kpam.modeling_kpam import KeypointNet
from yodo.baselines.kpam.train import checkpoint_bytes, redraw
from yodo.errors import ArtifactError, YodoError
from yodo.observation import Frame, Intrinsics

NET = KpamNetConfig(widths=[4, 8, 8])
META = dict(keypoints=["bore_bottom", "bore_top"], crop_size=32,
            config=dict(crop_margin=0.25, crop_min_side_px=24.0))


@pytest.fixture
def checkpoint(tmp_path):
    def write(category="gear", variant="kpam2"):
        cfg = TrainKpamConfig(variant=variant, kpam_net=NET, data_dir="-", out_dir="-")
        cfg.category.name = category
        path = tmp_path / f"{category}_{variant}.pt"
        path.write_bytes(checkpoint_bytes(KeypointNet(NET, 2, variant == "kpam2"), cfg, META, {}))
        return path
    return write


def test_a_checkpoint_of_another_category_or_variant_is_refused(checkpoint):
    path = checkpoint("gear", "kpam2")
    assert load_model(path, category="gear", variant="kpam2").keypoints == ("bore_bottom", "bore_top")
    with pytest.raises(YodoError, match="category 'gear', not 'battery'"):
        load_model(path, category="battery")
    with pytest.raises(YodoError, match="variant 'kpam2', not 'kpam'"):
        load_model(path, variant="kpam")


def test_a_missing_or_corrupt_checkpoint_names_its_rule(tmp_path):
    with pytest.raises(ArtifactError, match="train_kpam"):
        load_model(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ArtifactError, match="corrupt checkpoint.*train_kpam"):
        load_model(bad)


def test_detection_gives_world_keypoints_and_unit_axes(checkpoint):
    model = load_model(checkpoint("gear", "kpam2"))
    K = Intrinsics(700.0, 700.0, 63.5, 47.5, 128, 96)
    depth = np.full((96, 128), 0.8, np.float32)
    mask = np.zeros((96, 128), bool)
    mask[40:60, 50:80] = True
    depth[mask] = 0.78
    T = np.eye(4)
    T[:3, 3] = (0.5, 0.0, 0.9)
    det = detect(model, Frame((mask * 200).astype(np.uint8), depth, np.zeros((96, 128), np.int32), K, T, 0.0), mask)
    assert det.points_world.shape == (2, 3) and np.allclose(np.linalg.norm(det.axes_world, axis=1), 1.0)
    assert np.allclose(det.points_world - T[:3, 3], det.points_camera)  # the camera's rotation is identity


def test_a_redrawn_crop_keeps_each_keypoint_on_the_same_image_content():
    gray = np.zeros((96, 128), np.uint8)
    gray[45:48, 60:63] = 255  # a bright spot at the keypoint (61, 46)
    mask = np.zeros((96, 128), bool)
    mask[35:60, 50:80] = True
    box = crop_box(mask)
    c = take(gray, np.full((96, 128), 0.8, np.float32), mask, box, 32)
    uv = np.array([[61.0, 46.0], [70.0, 50.0]])
    batch = dict(gray=c.gray[None], depth=c.depth[None], mask=c.mask[None], box=box[None],
                 uv=uv[None], kp_depth=np.full((1, 2), 0.8, np.float32),
                 axis_camera=np.zeros((1, 2, 3), np.float32))
    as_stored = redraw(batch, None, NET)
    assert np.allclose(as_stored["uv"][0].numpy(), to_crop(uv, box, 32), atol=1e-5)
    drawn = redraw(batch, np.random.default_rng(3), KpamNetConfig(augment_gray=0.0, augment_mask_drop=0.0))
    x, y = np.round(drawn["uv"][0, 0].numpy()).astype(int)
    assert drawn["x"][0, 0, y, x] > 0.4  # the bright spot, wherever the new box put it
    assert np.allclose(to_image(drawn["uv"][0].numpy(), drawn["box"][0], 32), uv, atol=1e-4)
