"""Image batches for descriptor models (tkc/images.py): uint8 RGB [H, W, 3] -> float [B, 3, H, W]."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.errors import InputError
from tkc.images import images_to_tensor
from tkc.testing import assert_says


def test_a_batch_is_channels_first_in_0_1():
    a = np.zeros((4, 5, 3), np.uint8)
    a[1, 2] = (255, 0, 51)
    t = images_to_tensor([a, np.full((4, 5, 3), 255, np.uint8)])
    assert tuple(t.shape) == (2, 3, 4, 5) and t.dtype.is_floating_point
    assert t[0, :, 1, 2].tolist() == pytest.approx([1.0, 0.0, 0.2]) and float(t[1].min()) == 1.0


@pytest.mark.parametrize("images, facts", [
    ([], {"says": "no images to describe"}),
    ([np.zeros((4, 5, 3), np.uint8), np.zeros((4, 6, 3), np.uint8)], {"says": "images of different sizes in one batch"}),
    ([np.zeros((4, 5), np.uint8)], {"allowed": "RGB images of shape [H, W, 3]", "says": "got (4, 5)"}),
])
def test_a_bad_batch_is_one_sentence(images, facts):
    with pytest.raises(InputError) as e:
        images_to_tensor(images)
    assert_says(e, **facts)
