"""Reconstruction: colour change -> slopes (the calibration's model) -> height (Poisson) and normals.

Conventions: ``height_mm`` [H, W] float32, mm, 0 = the undeformed gel, positive = pressed into the
gel; ``normals`` [H, W, 3] float32 unit vectors ``(-gx, -gy, 1) / |.|`` of the surface
``z = height_mm(u, v)`` (``gx = dh/du``, ``gy = dh/dv`` per mm; a flat gel is ``(0, 0, 1)``);
``contact`` [H, W] bool: the real contact, where the gel is pressed in by more than 0.02 mm, 5 % of
the peak and :data:`CONTACT_FRACTION` of the highest height within :data:`CONTACT_RADIUS_MM` (the
gel's skirt around a contact is lower than that); ``pressed`` [H, W] bool: pressed in by more than
0.02 mm and 5 % of the peak (the contact and its skirt).
"""
from __future__ import annotations

import cv2
import numpy as np

from tkc.shape.calibration import Calibration
from tkc.shape.circles import colour_change
from tkc.shape.poisson import integrate
from tkc.types import Shape  # the value (tkc.events carries it): re-exported

#: colour distance (levels, blurred) below which a pixel's slope is taken as zero (noise).
MASK_FLOOR = 6.0
#: the zero level: this (low) percentile of the height where the colour does not change. Not the median:
#: an object's flat face pressed into the gel changes no colour either, and may fill most of the view.
ZERO_PERCENTILE = 2.0
#: height (mm) above which a pixel counts as in contact (Shape.contact, contact_area_mm2).
CONTACT_MM = 0.02
#: the contact is where the height exceeds this fraction of the highest height within
#: CONTACT_RADIUS_MM: the skirt of gel pulled down around a contact is lower. On simulated balls
#: the contact is then 0.94-1.09x the geometric contact circle (the pressed area 1.6-1.9x).
CONTACT_FRACTION = 0.2
CONTACT_RADIUS_MM = 4.0


def real_contact(height_mm: np.ndarray, mm_per_px: tuple[float, float]) -> np.ndarray:
    """``[H, W]`` bool: the contact of ``height_mm [H, W]`` (mm) without the gel's skirt (module
    docstring); the local maximum is taken at 1/4 resolution."""
    h, w = height_mm.shape
    small = cv2.resize(height_mm, (max(1, w // 4), max(1, h // 4)), interpolation=cv2.INTER_AREA)
    r = max(1, int(round(CONTACT_RADIUS_MM / (4 * float(np.sqrt(mm_per_px[0] * mm_per_px[1]))))))
    local = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    local = cv2.resize(local, (w, h), interpolation=cv2.INTER_LINEAR)
    floor = max(CONTACT_MM, 0.05 * float(height_mm.max()))
    return height_mm > np.maximum(np.float32(floor), np.float32(CONTACT_FRACTION) * local)


def slopes(image: np.ndarray, background: np.ndarray, calibration: Calibration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(gx, gy, mask)``: the model's slopes (times the calibration's height gain) where the colour
    changes, zero elsewhere."""
    h, w = image.shape[:2]
    mag = colour_change(image, background)
    mask = cv2.dilate((mag > MASK_FLOOR).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))) > 0
    idx = np.flatnonzero(mask)
    diff = (image.astype(np.float32) - background.astype(np.float32)).reshape(-1, 3)[idx]
    g = calibration.model.predict_factored(diff, idx, h, w)
    if calibration.height_gain != 1.0:
        g = g * np.float32(calibration.height_gain)
    gx = np.zeros(h * w, np.float32)
    gy = np.zeros(h * w, np.float32)
    gx[idx], gy[idx] = g[:, 0], g[:, 1]
    return gx.reshape(h, w), gy.reshape(h, w), mask


class PoissonReconstruction:
    """The default reconstruction model (registered as ``poisson`` in the ``tkc.reconstruction``
    entry-point group): the calibration's colour -> slope model, then DCT Poisson integration."""

    def reconstruct(self, image: np.ndarray, background: np.ndarray, calibration: Calibration) -> Shape:
        gx, gy, mask = slopes(image, background, calibration)
        su, sv = calibration.mm_per_px
        hgt = integrate(gx * np.float32(su), gy * np.float32(sv), np.float32)  # float32: 1e-6 mm of a 1 mm press
        # the no-contact gel is the zero level
        flat = hgt[~mask]
        hgt -= np.float32(np.percentile(flat[:: max(1, len(flat) // 4000)], ZERO_PERCENTILE)) if len(flat) else hgt.min()
        n = np.empty(gx.shape + (3,), np.float32)
        inv = 1.0 / np.sqrt(gx * gx + gy * gy + 1)
        n[..., 0], n[..., 1], n[..., 2] = -gx * inv, -gy * inv, inv
        # pressed: in by more than CONTACT_MM and 5 % of the peak (a face pressed flat changes no
        # colour but is in contact); the contact: that without the skirt
        hgt = hgt.astype(np.float32)
        pressed = hgt > max(CONTACT_MM, 0.05 * float(hgt.max()))
        return Shape(hgt, n.astype(np.float32), real_contact(hgt, (su, sv)), (su, sv), pressed)
