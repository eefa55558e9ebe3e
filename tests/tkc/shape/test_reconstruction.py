"""tkc.shape.reconstruction: colour change -> slopes -> height and normals, and the real contact."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.shape.calibration import Calibration
from tkc.shape.model import PolyModel
from tkc.shape.reconstruction import PoissonReconstruction, real_contact, slopes

H, W, MM = 60, 80, 0.1


def _calibration(gain=0.02):
    """A linear colour model: gx = gain * (red change), gy = gain * (green change), per level."""
    coef = np.zeros((4, 2))  # features 1, r, g, b (colour degree 1, position degree 0), scaled by 1/64
    coef[1, 0] = coef[2, 1] = gain * 64
    return Calibration(PolyModel(1, 0, coef), (MM, MM), (H, W), [], np.zeros(3))


def _frames(k=2.0, radius=20):
    bg = np.full((H, W, 3), 100, np.uint8)
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float64)
    du, dv = uu - 40, vv - 30
    inside = du ** 2 + dv ** 2 < radius ** 2
    img = bg.astype(np.float64)
    img[..., 0] += np.where(inside, -k * du, 0)  # gx = -c (u - 40): a dome peaking at (40, 30)
    img[..., 1] += np.where(inside, -k * dv, 0)
    return np.clip(img, 0, 255).astype(np.uint8), bg


def test_a_frame_equal_to_its_background_is_flat_and_out_of_contact():
    _, bg = _frames()
    s = PoissonReconstruction().reconstruct(bg, bg, _calibration())
    assert s.height_mm.dtype == np.float32 and s.normals.dtype == np.float32
    assert np.abs(s.height_mm).max() < 1e-6
    assert np.allclose(s.normals, [0, 0, 1])
    assert not s.contact.any() and not s.pressed.any()
    assert s.mm_per_px == (MM, MM)


def test_slopes_follow_the_model_where_the_colour_changes_and_are_zero_elsewhere():
    img, bg = _frames()
    gx, gy, mask = slopes(img, bg, _calibration())
    assert gx.shape == gy.shape == mask.shape == (H, W)
    assert gx[30, 50] == pytest.approx(0.02 * -20, abs=1e-4)  # red change -2 * 10 levels
    assert gy[40, 40] == pytest.approx(0.02 * -20, abs=1e-4)
    assert not mask[0, 0] and gx[0, 0] == 0 and gy[0, 0] == 0


def test_a_dome_reconstructs_pressed_in_at_its_centre_with_unit_normals():
    img, bg = _frames()
    s = PoissonReconstruction().reconstruct(img, bg, _calibration())
    v, u = np.unravel_index(np.argmax(s.height_mm), s.height_mm.shape)
    assert abs(u - 40) <= 2 and abs(v - 30) <= 2
    assert s.depth_mm > 0.1
    assert s.contact[30, 40] and s.pressed[30, 40]
    assert not s.contact[2, 2]
    assert np.linalg.norm(s.normals, axis=-1) == pytest.approx(np.ones((H, W)), abs=1e-5)
    assert s.normals[30, 50, 0] > 0  # the normal (-gx, -gy, 1) leans away from the peak along +u


def test_real_contact_leaves_out_the_skirt_and_the_flat_gel():
    h = np.zeros((80, 80), np.float32)
    h[30:50, 30:50] = 1.0   # the contact
    h[20:60, 20:30] = 0.1   # a skirt beside it: above 0.02 mm and 5 % of the peak, below 20 % of the local peak
    c = real_contact(h, (0.1, 0.1))
    assert c[40, 40] and not c[40, 22] and not c[5, 5]


def test_real_contact_of_a_shallow_press_uses_the_absolute_floor():
    h = np.full((40, 40), 0.015, np.float32)  # everywhere below CONTACT_MM
    assert not real_contact(h, (0.1, 0.1)).any()
    h[10:20, 10:20] = 0.03
    assert real_contact(h, (0.1, 0.1))[15, 15]
