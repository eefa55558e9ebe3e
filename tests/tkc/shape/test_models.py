"""Reconstruction models: the default is registered in the ``tkc.reconstruction`` entry-point
group, and any object with ``reconstruct(image, background, calibration) -> Shape`` replaces it."""
from __future__ import annotations

import numpy as np
import pytest
from shape_testing import calibration, presses

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc.shape import Shape, model, models, reconstruct
from tkc.shape.reconstruction import PoissonReconstruction


def test_the_default_model_is_registered():
    assert "poisson" in models()
    assert isinstance(model("poisson"), PoissonReconstruction)


def test_any_object_with_reconstruct_replaces_the_model():
    class Flat:
        def reconstruct(self, image, background, calibration):
            h, w = image.shape[:2]
            n = np.zeros((h, w, 3), np.float32)
            n[..., 2] = 1
            return Shape(np.zeros((h, w), np.float32), n, np.zeros((h, w), bool), calibration.mm_per_px)

    bg, _, held = presses()
    s = reconstruct(held[0].image, bg, calibration(), using=Flat())
    assert s.depth_mm == 0.0 and s.contact_area_mm2 == 0.0


def test_an_unknown_model_is_one_sentence():
    bg, _, held = presses()
    with pytest.raises(ConfigError) as e:
        reconstruct(held[0].image, bg, calibration(), using="learned")
    assert_says(e, value="'learned'", allowed="available: poisson", says="unknown reconstruction model")
