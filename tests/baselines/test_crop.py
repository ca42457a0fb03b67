import numpy as np
import pytest

from yodo.baselines.crop import crop_box, take, to_crop, to_image
from yodo.errors import YodoError


def test_the_crop_is_centred_on_the_mask_and_maps_back_to_the_image():
    mask = np.zeros((48, 64), bool)
    mask[10:20, 30:50] = True
    box = crop_box(mask, margin=0.25)
    assert box[2] == pytest.approx(25.0)
    assert to_image(np.array([15.5, 15.5]), box, 32) == pytest.approx([39.5, 14.5])  # the mask's centre
    uv = np.array([[33.2, 11.7], [45.0, 18.0]])
    assert to_image(to_crop(uv, box, 32), box, 32) == pytest.approx(uv)


def test_a_crop_samples_the_image_by_nearest_neighbour_and_is_zero_outside():
    gray = np.arange(48 * 64, dtype=np.int64).reshape(48, 64) % 251
    depth = np.full((48, 64), 0.7, np.float32)
    mask = np.zeros((48, 64), bool)
    mask[0:16, 0:16] = True  # at the corner: the box reaches outside the image
    box = crop_box(mask, margin=1.0)  # 32 px: one crop pixel per image pixel
    c = take(gray.astype(np.uint8), depth, mask, box, 32)
    assert c.gray.shape == c.depth.shape == c.mask.shape == (32, 32)
    assert (c.depth[:8, :8] == 0).all() and (c.depth[-8:, -8:] == np.float32(0.7)).all()
    centre = np.round(to_image(np.array([20.0, 20.0]), box, 32)).astype(int)
    assert c.gray[20, 20] == gray[centre[1], centre[0]]
    assert c.mask.sum() == 256


def test_an_empty_mask_has_no_crop():
    with pytest.raises(YodoError, match="empty"):
        crop_box(np.zeros((4, 4), bool))
