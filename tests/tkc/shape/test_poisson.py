"""Integration of a known gradient field returns its height."""
from __future__ import annotations

import numpy as np

from tkc.shape.poisson import integrate


def test_a_known_gradient_field_integrates_to_its_height():
    vv, uu = np.mgrid[0:120, 0:160].astype(np.float64)
    h = 0.8 * np.exp(-((uu - 70) ** 2 + (vv - 50) ** 2) / (2 * 15.0 ** 2)) - 0.3 * np.exp(-((uu - 120) ** 2 + (vv - 90) ** 2) / 200)
    gy, gx = np.gradient(h)
    out = integrate(gx, gy)
    out += h.mean() - out.mean()
    assert np.sqrt(((out - h) ** 2).mean()) < 2e-3 * np.abs(h).max()


def test_a_bump_cut_by_the_border_integrates_too():
    vv, uu = np.mgrid[0:100, 0:100].astype(np.float64)
    h = np.exp(-((uu - 95) ** 2 + (vv - 50) ** 2) / (2 * 12.0 ** 2))
    gy, gx = np.gradient(h)
    out = integrate(gx, gy)
    out += h.mean() - out.mean()
    assert np.abs(out - h).max() < 0.01


def test_zero_gradients_give_a_flat_height():
    z = np.zeros((40, 60))
    assert np.abs(integrate(z, z)).max() < 1e-12
