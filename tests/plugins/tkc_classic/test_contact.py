"""tkc_classic.contact: the goal's texture measure and the field the contact descriptor registers
(a smooth goal with a gel calibration: tests/plugins/tkc_classic/test_shape.py)."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_classic.contact import SMOOTH_BELOW, ContactDescriptor, texture

from tkc import registry
from tkc.errors import ConfigError
from tkc.field import contact_field


def _frames(h=96, w=128, amplitude=40):
    bg = np.full((h, w, 3), 120, np.uint8)
    v, u = np.mgrid[0:h, 0:w]
    squares = (((u // 8) + (v // 8)) % 2 * amplitude).astype(np.int16)
    pressed = np.where((abs(u - 64) < 30) & (abs(v - 48) < 30), squares, 0)[..., None]  # a patch of squares
    img = np.clip(bg.astype(np.int16) + pressed, 0, 255)
    return img.astype(np.uint8), bg


def test_an_untouched_gel_has_no_texture_and_a_textured_contact_has_much():
    img, bg = _frames()
    assert texture(bg, bg) == pytest.approx(0.0, abs=1e-6)
    assert texture(img, bg) > SMOOTH_BELOW
    assert texture(_frames(amplitude=80)[0], bg) > texture(img, bg)  # it grows with the contrast


def test_the_field_is_the_contact_field():
    img, bg = _frames()
    d = ContactDescriptor()
    np.testing.assert_array_equal(d.field(img, bg), contact_field(img, bg))


def test_a_textured_goal_registers_the_contact_field_and_its_record_says_so():
    img, bg = _frames()
    d = registry.build("descriptor", {"name": "contact"}, registry.BuildContext())
    fn, info = d.field_for(img, bg)
    assert info["field"] == "contact" and info["kept"] == 1.0
    assert info["texture"] == round(texture(img, bg), 2) and "smooth" not in info
    assert fn == d.field


def test_smooth_contact_keeps_the_contact_field_whatever_the_texture():
    _, bg = _frames()
    d = ContactDescriptor(smooth="contact")
    fn, info = d.field_for(bg, bg)  # no texture at all
    assert info["field"] == "contact" and "smooth" not in info and fn == d.field


def test_with_smooth_shape_a_textured_goal_never_takes_the_smooth_path():
    img, bg = _frames()
    asked = []
    ctx = registry.BuildContext()
    from tkc.shape import SHARED_CALIBRATION

    ctx.shared[SHARED_CALIBRATION] = lambda: asked.append(1)  # a gel calibration asked for is recorded
    d = registry.build("descriptor", {"name": "contact", "smooth": "shape"}, ctx)
    fn, info = d.field_for(img, bg)
    assert info["field"] == "contact" and "smooth" not in info and fn == d.field and not asked
    assert not hasattr(fn(img, bg), "pairs")  # a plain field: every stage treats it exactly as before


def test_a_smooth_goal_without_a_gel_calibration_falls_back_to_the_contact_field_and_says_why():
    _, bg = _frames()
    d = registry.build("descriptor", {"name": "contact", "smooth": "shape"}, registry.BuildContext())
    fn, info = d.field_for(bg, bg)
    assert info["field"] == "contact" and info["smooth"] == "no gel calibration (sensor.calibration_file): the contact field"
    assert fn == d.field


@pytest.mark.parametrize("opts, words", [({"smooth": "magic"}, "smooth"), ({"smooth_below": -1.0}, "smooth_below")])
def test_bad_options_are_one_sentence(opts, words):
    with pytest.raises(ConfigError, match=words):
        registry.build("descriptor", {"name": "contact", **opts})
