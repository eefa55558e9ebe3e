"""The contact circle of a ball press, found from the colour difference to the no-contact frame.

1. ``|image - background|`` (per-pixel colour distance), lightly blurred;
2. threshold (a fixed noise floor or a fraction of the strongest change, whichever is higher),
   morphological clean-up, the largest blob with its holes filled (a ball's flat top changes no
   colour, so the raw blob is a ring);
3. an algebraic least-squares circle fit to the blob's outline;
4. refinement along 90 rays from the centre, each normalised by its own peak (uneven lighting
   makes one side brighter): the centre is the circle through the rays' peaks of colour change,
   the radius the median distance at which each ray falls to half its peak outside it (the
   slope, hence the colour change, is largest near the contact's rim and falls off where the gel
   bends away from the ball).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: colour distance (levels) below which a pixel shows no contact: real Mini frames differ from
#: their background by std 1.6-3 per channel between captures.
NOISE_FLOOR = 12.0


@dataclass(frozen=True)
class Circle:
    """A contact circle in pixels: centre ``(u, v)`` and radius."""

    u: float
    v: float
    r: float

    def as_dict(self) -> dict[str, float]:
        return {"u": round(self.u, 3), "v": round(self.v, 3), "r": round(self.r, 3)}


def colour_change(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Per-pixel colour distance ``[H, W]`` float32 (levels) to the background, blurred 1.5 px."""
    d = image.astype(np.float32) - background.astype(np.float32)
    mag = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    return cv2.GaussianBlur(mag, (0, 0), 1.5)


def contact_blob(mag: np.ndarray, floor: float = NOISE_FLOOR) -> np.ndarray | None:
    """The largest connected region of contact ``[H, W]`` bool (holes filled), or None."""
    peak = float(np.percentile(mag, 99.9))
    if peak < 2 * floor:
        return None
    thr = max(floor, 0.15 * peak)
    m = (mag > thr).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    m = cv2.morphologyEx(cv2.morphologyEx(m, cv2.MORPH_CLOSE, k), cv2.MORPH_OPEN, k)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    c = max(contours, key=cv2.contourArea)
    if cv2.contourArea(c) < 20:
        return None
    out = np.zeros_like(m)
    cv2.drawContours(out, [c], -1, 1, thickness=-1)
    return out.astype(bool)


def fit_circle(points: np.ndarray) -> Circle:
    """Algebraic (Kasa) least-squares circle through ``points [N, 2]`` (u, v)."""
    x, y = points[:, 0].astype(np.float64), points[:, 1].astype(np.float64)
    a = np.stack([x, y, np.ones_like(x)], 1)
    b = x * x + y * y
    (c0, c1, c2), *_ = np.linalg.lstsq(a, b, rcond=None)
    u, v = c0 / 2, c1 / 2
    return Circle(float(u), float(v), float(np.sqrt(max(c2 + u * u + v * v, 0.0))))


def _outline(blob: np.ndarray) -> np.ndarray:
    contours, _ = cv2.findContours(blob.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=len)[:, 0, :].astype(np.float64)


def _inside_image(blob: np.ndarray) -> np.ndarray:
    """Outline points of the blob that are not on the image border."""
    h, w = blob.shape
    p = _outline(blob)
    keep = (p[:, 0] > 1) & (p[:, 0] < w - 2) & (p[:, 1] > 1) & (p[:, 1] < h - 2)
    return p[keep]


def ray_edges(mag: np.ndarray, c: Circle, rays: int = 90, level: float | None = 0.5) -> np.ndarray:
    """Edge points ``[N, 2]`` along ``rays`` rays from the centre: on each ray, outside the peak of
    the colour change (within 0.5-1.4 r), where it falls to ``level`` times that peak (None: the
    peak itself). Each ray is normalised by its own peak, so uneven lighting does not pull the
    circle towards the brighter side."""
    h, w = mag.shape
    step = 0.25
    t = np.arange(0.0, 1.8 * c.r + 2, step)
    ang = np.linspace(0, 2 * np.pi, rays, endpoint=False)
    mu = (c.u + np.cos(ang)[:, None] * t[None]).astype(np.float32)
    mv = (c.v + np.sin(ang)[:, None] * t[None]).astype(np.float32)
    prof = cv2.remap(mag.astype(np.float32), mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0)
    out = []
    lo, hi = int(0.5 * c.r / step), int(1.4 * c.r / step) + 1
    for i in range(rays):
        p = prof[i]
        if np.any(p[: hi] < 0):  # the ray leaves the image
            continue
        k = lo + int(np.argmax(p[lo:hi]))
        if level is None:
            j = float(k)
        else:
            below = np.nonzero(p[k:] < level * p[k])[0]
            if not len(below) or np.any(p[k: k + below[0] + 1] < 0):
                continue
            j1 = k + int(below[0])
            j = j1 - 1 + (p[j1 - 1] - level * p[k]) / max(p[j1 - 1] - p[j1], 1e-9)
        out.append((mu[i, 0] + np.cos(ang[i]) * j * step - mu[i, 0] + c.u, c.v + np.sin(ang[i]) * j * step))
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def refine(mag: np.ndarray, c: Circle) -> Circle:
    """Centre from the circle through the rays' peaks (symmetric about the true centre, however
    uneven the lighting), radius the median distance of the rays' half-peak fall-off from it."""
    for _ in range(3):
        pts = ray_edges(mag, c, level=None)
        if len(pts) < 12:
            return c
        centre = fit_circle(pts)
        c = Circle(centre.u, centre.v, c.r)
        half = ray_edges(mag, c, level=0.5)
        if len(half) < 12:
            return c
        c = Circle(c.u, c.v, float(np.median(np.hypot(half[:, 0] - c.u, half[:, 1] - c.v))))
    return c


def find_circle(image: np.ndarray, background: np.ndarray) -> tuple[Circle | None, str]:
    """``(circle, "")`` or ``(None, reason)`` for one press (the reason completes "the press ...")."""
    mag = colour_change(image, background)
    blob = contact_blob(mag)
    if blob is None:
        return None, f"shows no contact (its largest colour change, {float(mag.max()):.0f} levels, is at the noise level)"
    pts = _inside_image(blob)
    if len(pts) < 12:
        return None, "shows a contact that fills the image border to border"
    c = refine(mag, fit_circle(pts))
    return c, ""
