"""Measures of a reconstruction: the sphere fitted to a ball press, height errors against truth."""
from __future__ import annotations

import numpy as np


def fit_sphere(height_mm: np.ndarray, mm_per_px: tuple[float, float], fraction: float = 0.3) -> tuple[float, np.ndarray]:
    """``(diameter_mm, centre_xyz_mm)`` of the algebraic least-squares sphere through the height
    map's points above ``fraction`` of its peak (x, y from the pixel grid, z the height)."""
    h = np.asarray(height_mm, dtype=np.float64)
    sel = h > fraction * h.max()
    vv, uu = np.nonzero(sel)
    x, y, z = uu * mm_per_px[0], vv * mm_per_px[1], h[sel]
    a = np.stack([x, y, z, np.ones_like(x)], 1)
    b = x * x + y * y + z * z
    (c0, c1, c2, c3), *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = np.array([c0, c1, c2]) / 2
    return float(2 * np.sqrt(max(c3 + (centre ** 2).sum(), 0.0))), centre


def height_errors_um(height_mm: np.ndarray, truth_mm: np.ndarray, region: np.ndarray | None = None) -> tuple[float, float]:
    """``(rms, max)`` absolute height error in µm over ``region`` (default: everywhere)."""
    e = np.asarray(height_mm, np.float64) - np.asarray(truth_mm, np.float64)
    if region is not None:
        e = e[region]
    if e.size == 0:
        return 0.0, 0.0
    return float(1e3 * np.sqrt((e ** 2).mean())), float(1e3 * np.abs(e).max())
