"""tkc.shape.metrics: the sphere fitted to a ball press, the height errors against truth."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.shape.metrics import fit_sphere, height_errors_um


def _cap(radius_mm=3.0, depth_mm=0.6, mm=0.05, n=121):
    """A spherical cap pressed ``depth_mm`` into the gel, centred on an ``n x n`` grid."""
    c = (n - 1) / 2 * mm
    yy, xx = np.mgrid[0:n, 0:n] * mm
    r2 = (xx - c) ** 2 + (yy - c) ** 2
    z = np.sqrt(np.maximum(radius_mm ** 2 - r2, 0)) - (radius_mm - depth_mm)
    return np.maximum(z, 0).astype(np.float32), c


def test_fit_sphere_recovers_the_ball_diameter_and_centre():
    h, c = _cap()
    d, centre = fit_sphere(h, (0.05, 0.05))
    assert d == pytest.approx(6.0, rel=1e-3)
    assert centre[:2] == pytest.approx([c, c], abs=1e-3)
    assert centre[2] == pytest.approx(-(3.0 - 0.6), abs=1e-3)  # the ball's centre is behind the gel


def test_fit_sphere_uses_the_pixel_pitch():
    h, _ = _cap(mm=0.05)
    d, _ = fit_sphere(h, (0.1, 0.1))  # the same heights on a coarser grid: a different (wider) surface
    assert d != pytest.approx(6.0, rel=1e-2)


def test_height_errors_rms_and_max_in_micrometres():
    truth = np.zeros((4, 4), np.float32)
    h = truth.copy()
    h[0, 0] = 0.004  # 4 um at one pixel of 16
    rms, worst = height_errors_um(h, truth)
    assert worst == pytest.approx(4.0, rel=1e-4)
    assert rms == pytest.approx(4.0 / 4, rel=1e-4)  # sqrt(16 / 16) = 1


def test_height_errors_over_a_region_only():
    truth = np.zeros((2, 2))
    h = np.array([[0.001, 0.010], [0.001, 0.001]])
    region = np.array([[True, False], [True, True]])
    assert height_errors_um(h, truth, region) == pytest.approx((1.0, 1.0))
    assert height_errors_um(h, truth, np.zeros((2, 2), bool)) == (0.0, 0.0)
