"""The contact circle of a simulated press, found automatically."""
from __future__ import annotations

import numpy as np
from shape_testing import presses

from tkc.shape.circles import find_circle


def test_the_circle_of_each_simulated_press_is_found():
    bg, cal, held = presses()
    for p in cal + held:
        c, why = find_circle(p.image, bg)
        assert why == ""
        assert np.hypot(c.u - p.centre_px[0], c.v - p.centre_px[1]) < 1.0
        assert abs(c.r - p.contact_radius_px) < 0.12 * p.contact_radius_px


def test_a_frame_without_contact_has_no_circle():
    bg, cal, _ = presses()
    c, why = find_circle(bg, bg)
    assert c is None and "shows no contact" in why
