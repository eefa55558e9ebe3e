"""tkc_sim.presses: a rendered ball press and its exact truth (on a small renderer)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tkc_sim.optics import Renderer
from tkc_sim.presses import CALIBRATION_PRESSES, ball_press, indentation


@pytest.fixture(scope="module")
def renderer():
    saved = torch.get_num_threads()
    torch.set_num_threads(1)
    yield Renderer((60, 80), (0.1, 0.1))
    torch.set_num_threads(saved)


def test_indentation_samples_the_pixels_plus_a_margin_and_is_never_negative(renderer):
    ind = indentation(renderer, lambda x, y: x - 2.0, margin=3)  # x in mm from the first pixel
    assert ind.shape == (60 + 6, 80 + 6) and ind.dtype == torch.float32
    assert ind.min() == 0.0  # clamped
    assert ind[0, -1].item() == pytest.approx((80 + 2) * 0.1 - 2.0, abs=1e-5)  # column 82 px: u = 79 + 3


def test_a_ball_press_has_its_depth_centre_and_contact_circle(renderer):
    p = ball_press(renderer, diameter_mm=4.0, depth_mm=0.5, centre_px=(40, 30), rng=np.random.default_rng(0))
    assert p.image.shape == p.background.shape == (60, 80, 3) and p.image.dtype == np.uint8
    assert p.height_mm.shape == p.indent_mm.shape == (60, 80) and p.height_mm.dtype == np.float32
    assert p.indent_mm.max() == pytest.approx(0.5, abs=1e-4)
    v, u = np.unravel_index(np.argmax(p.height_mm), p.height_mm.shape)
    assert (u, v) == (40, 30) and p.centre_px == (40.0, 30.0)
    assert p.contact_radius_px == pytest.approx(math.sqrt(2.0 ** 2 - 1.5 ** 2) / 0.1)
    d = np.abs(p.image.astype(int) - p.background.astype(int)).max(-1)
    assert d[30, 40 + 8] > d[2, 2] + 10  # the contact changes the colour, the far gel barely


def test_the_calibration_presses_cover_three_ball_sizes_inside_the_view():
    assert {d for d, _, _ in CALIBRATION_PRESSES} >= {4.0, 6.0, 8.0}
    assert all(0 < depth < d / 2 and 0 <= c[0] < 320 and 0 <= c[1] < 240 for d, depth, c in CALIBRATION_PRESSES)
