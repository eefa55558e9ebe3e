"""tkc.shape.picture: the frame | height | shading picture of a reconstruction."""
from __future__ import annotations

import numpy as np

from tkc.shape.picture import height_picture
from tkc.types import Shape


def _shape(h):
    n = np.zeros(h.shape + (3,), np.float32)
    n[..., 2] = 1
    return Shape(h.astype(np.float32), n, h > 0, (0.1, 0.1))


def test_the_picture_is_three_panels_wide_and_starts_with_the_frame():
    img = np.random.default_rng(0).integers(0, 256, (40, 60, 3), dtype=np.uint8)
    h = np.zeros((40, 60))
    h[10:20, 10:20] = 0.5
    out = height_picture(img, _shape(h))
    assert out.shape == (40, 180, 3) and out.dtype == np.uint8
    assert np.array_equal(out[:, :60], img)  # the frame, untouched (the peak label is written right of it)


def test_the_height_panel_colours_the_peak_unlike_the_flat_gel():
    img = np.zeros((40, 60, 3), np.uint8)
    h = np.zeros((40, 60))
    h[25:35, 25:35] = 0.5
    out = height_picture(img, _shape(h))
    assert not np.array_equal(out[30, 60 + 30], out[38, 60 + 2])


def test_the_shading_panel_of_a_flat_gel_is_uniform_grey():
    img = np.zeros((40, 60, 3), np.uint8)
    out = height_picture(img, _shape(np.zeros((40, 60))))  # a zero peak: no division by zero
    shade = out[20:, 120:]  # below the peak label, which may run into this panel
    expected = int(0.7 / np.linalg.norm([-0.5, -0.5, 0.7]) * 255)
    assert np.all(shade == expected)
