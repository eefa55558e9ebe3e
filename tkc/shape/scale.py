"""The calibration's height gain: the colour -> slope fit shrinks slopes toward zero (a least-squares
fit on noisy colours attenuates), so reconstructed balls come out flatter than they are (the real
GelSLAM presses: the fitted sphere 2-3 % too large on the calibration's own presses, 3-5 % on
held-out ones). The gain is measured on the calibration's own presses, whose geometry is known:
for each press whose contact circle is wholly in view, the factor on its reconstructed height that
makes the fitted sphere (:func:`tkc.shape.metrics.fit_sphere`) the ball's diameter; the median of
those factors scales every slope (:func:`tkc.shape.reconstruction.slopes`)."""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from tkc.shape.calibration import Calibration, calibrate_slopes, in_view
from tkc.shape.metrics import fit_sphere
from tkc.shape.reconstruction import PoissonReconstruction

#: the gain is measured only where it is plausible: a factor outside this range means the presses or
#: the fit are wrong, and the calibration keeps a gain of 1 with the reason in its ``fit`` record.
GAIN_RANGE = (0.7, 1.4)
#: a press's circle must be at least this much in view for its sphere to be fitted.
WHOLE_IN_VIEW = 0.99


def press_gain(height_mm: np.ndarray, ball_mm: float, mm_per_px: tuple[float, float], rounds: int = 4) -> float:
    """The factor ``k`` on ``height_mm`` ``[H, W]`` (mm) for which the fitted sphere of ``k * height``
    has the diameter ``ball_mm`` (fixed point: the fitted radius goes as ``1 / k`` for a shallow cap)."""
    k = 1.0
    for _ in range(rounds):
        d, _ = fit_sphere(k * height_mm, mm_per_px)
        if not (math.isfinite(d) and d > 0):
            return math.nan
        k *= d / ball_mm
    return k


def with_height_gain(calibration: Calibration, presses: Sequence[tuple[str, np.ndarray, float]],
                     background: np.ndarray) -> Calibration:
    """``calibration`` with its :attr:`~Calibration.height_gain` measured on ``presses`` (module doc),
    the ``(name, image, ball_mm)`` presses it was fitted on, in the same order (empty: a gain of 1);
    ``fit`` records the gain, the presses it came from and their spread."""
    if presses and len(presses) != len(calibration.presses):
        raise ValueError(f"{len(presses)} presses given, the calibration was fitted on {len(calibration.presses)}: "
                         f"give the presses it was fitted on, in the same order")
    base = replace(calibration, height_gain=1.0)
    gains = []
    for (_, image, ball), result in zip(presses, calibration.presses):  # one result per press, in order
        c = result.circle  # found by the fit; None: not used
        if c is None or in_view(c, image.shape[:2]) < WHOLE_IN_VIEW:
            continue
        k = press_gain(PoissonReconstruction().reconstruct(image, background, base).height_mm, float(ball), calibration.mm_per_px)
        if math.isfinite(k):
            gains.append(k)
    fit = dict(calibration.fit)
    if not gains:
        fit.update(height_gain=1.0, height_gain_presses=0, height_gain_note="no press wholly in view: gain 1")
        return replace(calibration, height_gain=1.0, fit=fit)
    g = float(np.median(gains))
    fit.update(height_gain_presses=len(gains), height_gain_spread=[round(float(np.percentile(gains, q)), 4) for q in (25, 75)])
    if not GAIN_RANGE[0] <= g <= GAIN_RANGE[1]:
        fit.update(height_gain=1.0, height_gain_note=f"measured {g:.3f}, outside {GAIN_RANGE}: gain 1")
        return replace(calibration, height_gain=1.0, fit=fit)
    fit["height_gain"] = round(g, 4)
    return replace(calibration, height_gain=g, fit=fit)


def calibrate(presses: Sequence[tuple[str, np.ndarray, float]], background: np.ndarray,
              mm_per_px: tuple[float, float], height_gain: bool = False, **options: Any) -> Calibration:
    """The gel calibration of ``(name, image, ball_mm)`` presses and their no-contact ``background``:
    the colour -> slope fit (:func:`tkc.shape.calibration.calibrate_slopes`, whose keyword
    ``options`` these are) and, with ``height_gain=True``, its height gain (:func:`with_height_gain`).
    Off by default: on the real GelSLAM presses it brings the held-out sphere diameters from a median
    error of 4.5 % to 3.8 % (13 -> 15 of 24 within 5 %), but on the simulator's gel it measures 0.982
    and makes the objects' heights and tilts slightly worse (median contact RMS 102 -> 104.5 µm, a
    10 deg tilt of the coin read 8.0 instead of 8.1 deg): docs/shape.md."""
    cal = calibrate_slopes(presses, background, mm_per_px, **options)
    return with_height_gain(cal, presses, background) if height_gain else cal
