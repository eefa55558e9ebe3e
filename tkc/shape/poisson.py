"""Height from a gradient field: the Poisson equation ``lap(h) = div(g)`` with Neumann (mirror)
boundaries, solved exactly for the 5-point Laplacian in the DCT-II basis (``scipy.fft``).

Units: ``gx``, ``gy`` are height increments per pixel step (along u = columns and v = rows) at
the pixel centres; ``h`` comes out in the same unit as the increments (mm when they are
``slope * mm_per_px``). The solution is defined up to a constant: this returns the one of zero
mean; the caller picks the reference level (:func:`tkc.shape.reconstruct` sets the
no-contact gel to 0).
"""
from __future__ import annotations

import numpy as np
from scipy import fft


_DENOMS: dict = {}


def _denominator(h: int, w: int, dtype: type) -> np.ndarray:
    """The 5-point Laplacian's eigenvalues ``[H, W]`` in the DCT-II basis (``[0, 0]`` set to 1); cached per shape."""
    key = (h, w, np.dtype(dtype).str)
    if key not in _DENOMS:
        ky = 2.0 * np.cos(np.pi * np.arange(h) / h) - 2.0
        kx = 2.0 * np.cos(np.pi * np.arange(w) / w) - 2.0
        denom = ky[:, None] + kx[None, :]
        denom[0, 0] = 1.0
        _DENOMS[key] = denom.astype(dtype)
    return _DENOMS[key]


def integrate(gx: np.ndarray, gy: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """Least-squares height ``[H, W]`` (``dtype``: float64, or float32 at half the cost) whose
    centred differences best match ``(gx, gy)``.

    The centre-of-pixel gradients are averaged onto the staggered grid (``h[v, u+1] - h[v, u]``),
    the divergence is taken with the Neumann boundary (zero flux out of the image) and the
    discrete Poisson equation is inverted in the DCT basis.
    """
    gx = np.asarray(gx, dtype=dtype)
    gy = np.asarray(gy, dtype=dtype)
    if gx.shape != gy.shape or gx.ndim != 2:
        raise ValueError(f"gradients of shapes {gx.shape} and {gy.shape}; both must be the same H x W")
    h, w = gx.shape
    # staggered forward differences; zero flux through the image border
    fx = np.zeros((h, w + 1), dtype)
    fy = np.zeros((h + 1, w), dtype)
    fx[:, 1:w] = 0.5 * (gx[:, :-1] + gx[:, 1:])
    fy[1:h, :] = 0.5 * (gy[:-1, :] + gy[1:, :])
    div = (fx[:, 1:] - fx[:, :-1]) + (fy[1:, :] - fy[:-1, :])
    d = fft.dctn(div, type=2, norm="ortho")
    d /= _denominator(h, w, dtype)
    d[0, 0] = 0.0
    return fft.idctn(d, type=2, norm="ortho")
