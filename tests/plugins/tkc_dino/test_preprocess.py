"""tkc_dino.preprocess: the reference's resize and normalisation, the image check, the patch-centre mapping."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from tkc_dino.preprocess import IMAGENET_MEAN, IMAGENET_STD, cell_centres, check_image, preprocess, resized_size

from tkc.errors import InputError


@pytest.mark.parametrize("hw, load, out", [((240, 320), 224, (224, 298)), ((320, 240), 224, (298, 224)),
                                           ((100, 100), 50, (50, 50)), ((240, 320), None, (240, 320))])
def test_resized_size_puts_the_short_side_at_load_size_and_truncates_the_long(hw, load, out):
    assert resized_size(*hw, load) == out


def test_check_image_accepts_rgb_uint8_and_returns_it():
    img = np.zeros((4, 5, 3), np.uint8)
    assert check_image(img) is img


@pytest.mark.parametrize("image, words", [
    ([[0]], "image 2 is a list, expected a numpy uint8 [H, W, 3] RGB array"),
    (np.zeros((4, 5), np.uint8), "image 2 has shape (4, 5) and dtype uint8; expected uint8 [H, W, 3] RGB"),
    (np.zeros((4, 5, 3), np.float32), "image 2 has shape (4, 5, 3) and dtype float32"),
    (np.zeros((0, 5, 3), np.uint8), "image 2 is empty (0x5 px)"),
])
def test_check_image_refuses_anything_else_in_one_sentence(image, words):
    with pytest.raises(InputError) as e:
        check_image(image, 2)
    assert words in str(e.value)


def test_preprocess_normalises_with_imagenet_statistics():
    img = np.zeros((4, 6, 3), np.uint8)
    img[..., 0], img[..., 1], img[..., 2] = 255, 0, 128
    x = preprocess([img, img], None)
    assert x.shape == (2, 3, 4, 6) and x.dtype == torch.float32
    want = [(1 - IMAGENET_MEAN[0]) / IMAGENET_STD[0], (0 - IMAGENET_MEAN[1]) / IMAGENET_STD[1],
            (128 / 255 - IMAGENET_MEAN[2]) / IMAGENET_STD[2]]
    assert x[0, :, 1, 2].tolist() == pytest.approx(want, abs=1e-6)


def test_preprocess_resizes_like_the_reference_and_keeps_a_uniform_image_uniform():
    img = np.full((24, 32, 3), 100, np.uint8)
    x = preprocess([img], 12)
    assert x.shape == (1, 3, 12, 16)
    assert torch.allclose(x[0, 0], torch.full((12, 16), (100 / 255 - IMAGENET_MEAN[0]) / IMAGENET_STD[0]), atol=1e-5)


def test_cell_centres_map_patch_centres_to_source_pixels():
    u, v = cell_centres((2, 3), stride=8, patch=8, resized=(16, 24), source=(16, 24))
    assert u.tolist() == [3.5, 11.5, 19.5] and v.tolist() == [3.5, 11.5]  # centre 4 in edge coordinates, -0.5
    u, v = cell_centres((1, 1), stride=8, patch=8, resized=(224, 298), source=(240, 320))
    assert u.item() == pytest.approx(4 * 320 / 298 - 0.5) and v.item() == pytest.approx(4 * 240 / 224 - 0.5)
    assert u.dtype == torch.float32
