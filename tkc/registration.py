"""Correspondence-free coarse registration of two tactile images of the same contact.

When no keypoint can be matched (the object crossed the sensor's boundary so far that the
keypoints left the view), the contact itself still says which way it moved: the background-
subtracted images show the object's edges and relief. This module finds the image translation
that best aligns the two "contact strength" maps, scoring each shift only over the region both
images see (so structure that left the view does not count against it). Where a direction is
unconstrained (e.g. an edge lies outside the view) it picks the smallest shift that explains
the images, so the step it suggests never overshoots what was seen.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tkc.types import Image


@dataclass(frozen=True)
class Registration:
    """Result of :func:`register`.

    Attributes:
        shift_px: ``(du, dv)`` pixels: the current image's content is the goal's moved by this.
        ncc: normalised correlation of the two maps over their overlap at that shift, in [-1, 1].
        overlap: fraction of the image both views share at that shift.
    """

    shift_px: tuple[float, float]
    ncc: float
    overlap: float


def contact_strength(image: Image, background: Image, scale: int = 4, sigma_px: float = 2.0,
                     highpass_px: float = 16.0) -> np.ndarray:
    """How much each place differs from the no-contact frame: ``[H//scale, W//scale]`` float32.

    The difference ``image - background`` band-passed (Gaussian blur of ``sigma_px`` minus one of
    ``highpass_px``: keeps edges and relief, drops slow illumination drift), its absolute value
    summed over the colour channels, minus its median (the noise floor; most of a tactile image
    is not touched), clipped at 0, area-downsampled by ``scale``.
    """
    diff = image.astype(np.float32) - background.astype(np.float32)
    d = cv2.GaussianBlur(diff, (0, 0), sigma_px) - cv2.GaussianBlur(diff, (0, 0), highpass_px)
    s = np.abs(d).sum(axis=2)
    s = np.maximum(s - np.median(s), 0.0)
    h, w = s.shape
    return cv2.resize(s, (max(1, w // scale), max(1, h // scale)), interpolation=cv2.INTER_AREA)


def register(goal: np.ndarray, current: np.ndarray, max_shift: int, min_overlap: float = 0.4,
             tolerance: float = 0.02) -> Registration | None:
    """Translation of ``current`` relative to ``goal`` (two maps ``[h, w]`` of one size), in cells.

    Every integer shift up to ``max_shift`` cells per axis whose overlap covers at least
    ``min_overlap`` of the map is scored by the zero-mean normalised correlation over the
    overlap; of the shifts within ``tolerance`` of the best score the smallest is returned.
    None when no shift has enough overlap or both maps are flat.
    """
    h, w = goal.shape
    scores = np.full((2 * max_shift + 1, 2 * max_shift + 1), -np.inf)
    overlaps = np.zeros_like(scores)
    for dv in range(-max_shift, max_shift + 1):
        v0, v1 = max(0, dv), min(h, h + dv)
        for du in range(-max_shift, max_shift + 1):
            u0, u1 = max(0, du), min(w, w + du)
            area = (v1 - v0) * (u1 - u0)
            if v1 <= v0 or u1 <= u0 or area < min_overlap * h * w:
                continue
            a = current[v0:v1, u0:u1]
            b = goal[v0 - dv : v1 - dv, u0 - du : u1 - du]
            a = a - a.mean()
            b = b - b.mean()
            den = float(np.sqrt((a * a).sum() * (b * b).sum()))
            if den > 1e-9:
                scores[dv + max_shift, du + max_shift] = float((a * b).sum()) / den
                overlaps[dv + max_shift, du + max_shift] = area / (h * w)
    best = float(scores.max())
    if not np.isfinite(best):
        return None
    dvs, dus = np.nonzero(scores >= best - tolerance)
    i = int(np.argmin((dvs - max_shift) ** 2 + (dus - max_shift) ** 2))
    dv, du = int(dvs[i]), int(dus[i])
    return Registration((float(du - max_shift), float(dv - max_shift)), float(scores[dv, du]), float(overlaps[dv, du]))


def register_images(goal: Image, current: Image, background: Image, max_shift_px: float, scale: int = 4,
                    min_overlap: float = 0.4, goal_map: np.ndarray | None = None) -> Registration | None:
    """:func:`register` on the contact-strength maps of two sensor images; shift in image pixels.

    ``goal_map``: ``contact_strength(goal, background, scale)`` if already computed (the goal
    is the same for every current image of a task).
    """
    g = contact_strength(goal, background, scale) if goal_map is None else goal_map
    c = contact_strength(current, background, scale)
    r = register(g, c, max(1, int(round(max_shift_px / scale))), min_overlap)
    if r is None:
        return None
    return Registration((r.shift_px[0] * scale, r.shift_px[1] * scale), r.ncc, r.overlap)
