"""``ecc``: whole-image registration instead of keypoint matching. The goal and current images
are aligned with a Euclidean (rotation + translation) warp — phase correlation for a coarse
shift, then OpenCV's ECC maximisation (Evangelidis & Psarakis 2008) over an image pyramid — and
each goal keypoint is mapped through the warp. Ignores the descriptors; needs the images that
descriptor models keep in :attr:`DenseDescriptors.image`."""
from __future__ import annotations

import math
from typing import Annotated, Literal

import cv2
import numpy as np

from tkc.alignment import band_pass
from tkc.errors import ConfigError, InputError
from tkc.interfaces import Correspondence
from tkc.settings import Range, checked
from tkc.types import DenseDescriptors, Image, Matches


def _gray(img: Image, sigma: float, highpass_sigma: float = 0.0) -> np.ndarray:
    """Gray float32 in [0, 1], blurred by ``sigma`` px, minus its ``highpass_sigma`` blur (if > 0)."""
    g = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    if sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), sigma)
    if highpass_sigma > 0:
        g = band_pass(g, 0.0, highpass_sigma, exact=True)
    return g


def _hann_window(shape: tuple[int, int]) -> np.ndarray:
    return cv2.createHanningWindow((shape[1], shape[0]), cv2.CV_32F)


class EccRegistration(Correspondence):
    """Euclidean image registration; ``current_uv = W(goal_uv)``; every score is the final ECC
    correlation coefficient (in [-1, 1], clipped to [0, 1]).

    Args:
        init: "phase" (phase-correlation shift first) or "identity".
        levels: pyramid levels (1 = full resolution only).
        iterations: most ECC iterations per level.
        eps: ECC convergence threshold.
        blur_sigma: Gaussian pre-blur in pixels.
        highpass_sigma: subtract a blur of this many pixels first (0 = off). The gel's static
            illumination does not move with the object and otherwise dominates the registration
            (it then finds no shift at all).
    """

    @checked("correspondence")
    def __init__(self, init: Literal["phase", "identity"] = "phase", levels: Annotated[int, Range(ge=1, le=8)] = 3,
                 iterations: Annotated[int, Range(ge=1)] = 100, eps: Annotated[float, Range(gt=0)] = 1e-5,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.5, highpass_sigma: Annotated[float, Range(ge=0)] = 4.0) -> None:
        self.init, self.levels, self.iterations, self.eps, self.blur_sigma = init, int(levels), int(iterations), float(eps), float(blur_sigma)
        self.highpass_sigma = float(highpass_sigma)

    def register(self, goal: Image, current: Image) -> tuple[np.ndarray, float]:
        """The 2x3 warp ``W`` with ``goal(x) ~ current(W x)`` (pixels) and the ECC coefficient.

        With ``init="phase"`` the pyramid starts from the phase-correlation shift; if that ends
        below a correlation of 0.9 (phase correlation is not rotation-invariant) it is also run
        from the identity and the better result is kept.
        """
        g, c = _gray(goal, self.blur_sigma, self.highpass_sigma), _gray(current, self.blur_sigma, self.highpass_sigma)
        pyr_g, pyr_c = [g], [c]
        for _ in range(self.levels - 1):
            pyr_g.append(cv2.pyrDown(pyr_g[-1]))
            pyr_c.append(cv2.pyrDown(pyr_c[-1]))
        starts = []
        if self.init == "phase":
            win = _hann_window(g.shape).astype(np.float64)
            (dx, dy), _ = cv2.phaseCorrelate(g.astype(np.float64), c.astype(np.float64), win)
            w0 = np.eye(2, 3, dtype=np.float32)
            w0[:, 2] = (dx, dy)
            starts.append(w0)
        starts.append(np.eye(2, 3, dtype=np.float32))
        best = (starts[0].astype(np.float64), -1.0)
        for w0 in starts:
            warp, rho = self._pyramid(pyr_g, pyr_c, w0)
            if rho > best[1]:
                best = (warp, rho)
            if best[1] >= 0.9:
                break
        return best[0], max(best[1], 0.0)

    def _pyramid(self, pyr_g: list[np.ndarray], pyr_c: list[np.ndarray], warp: np.ndarray) -> tuple[np.ndarray, float]:
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, self.iterations, self.eps)
        rho = -1.0
        warp = warp.copy()
        for lvl in range(self.levels - 1, -1, -1):
            s = 2.0 ** lvl
            w = warp.copy()
            w[:, 2] /= s
            try:
                r, w = cv2.findTransformECC(pyr_g[lvl], pyr_c[lvl], w, cv2.MOTION_EUCLIDEAN, crit, None, 1)
            except cv2.error:
                continue  # keep the previous level's warp when ECC does not converge
            w[:, 2] *= s
            warp, rho = w, float(r) if lvl == 0 else rho
        return warp.astype(np.float64), rho

    def match(self, goal: DenseDescriptors, current: DenseDescriptors, goal_uv: np.ndarray) -> Matches:
        if goal.image is None or current.image is None:
            raise ConfigError("correspondence ecc needs the images; use a descriptor that keeps them (sift, ncc)")
        gi, ci = np.asarray(goal.image), np.asarray(current.image)
        if gi.shape != ci.shape:
            raise InputError(f"ecc: goal image {gi.shape} and current image {ci.shape} differ in size")
        warp, rho = self.register(gi, ci)
        uv = np.asarray(goal_uv, dtype=np.float64).reshape(-1, 2)
        cur = uv @ warp[:, :2].T + warp[:, 2]
        score = float(np.clip(rho, 0.0, 1.0)) if math.isfinite(rho) else 0.0
        return Matches(goal_uv=uv, current_uv=cur, scores=np.full(len(uv), score), heatmaps=None)
