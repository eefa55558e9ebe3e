"""Ball presses rendered by the simulator with exact truth (for calibrating and testing
:mod:`tkc.shape`): the ball's indentation, the rendered image and the deformed gel's height.

    from tkc_sim.optics import Renderer
    from tkc_sim.presses import ball_press
    r = Renderer((240, 320), (0.0634, 0.0634))
    p = ball_press(r, diameter_mm=6.0, depth_mm=0.8, centre_px=(150, 110), rng=np.random.default_rng(0))
    p.image, p.background, p.height_mm, p.contact_radius_px
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from tkc_sim.optics import Renderer


@dataclass(frozen=True)
class Press:
    """One rendered press: ``image``/``background`` uint8 RGB; ``height_mm`` the deformed gel
    [H, W] float32 (mm, positive = pressed in; the renderer's :meth:`~Renderer.gel_surface`);
    ``indent_mm`` the ball's own indentation; the contact circle in px (centre, radius)."""

    image: np.ndarray
    background: np.ndarray
    height_mm: np.ndarray
    indent_mm: np.ndarray
    centre_px: tuple[float, float]
    contact_radius_px: float


def indentation(renderer: Renderer, height_fn, margin: int) -> torch.Tensor:
    """``height_fn(x_mm, y_mm) -> indentation (mm)`` sampled on the renderer's pixels plus ``margin``."""
    h, w = renderer.h, renderer.w
    vv, uu = torch.meshgrid(torch.arange(-margin, h + margin, dtype=torch.float64),
                            torch.arange(-margin, w + margin, dtype=torch.float64), indexing="ij")
    return height_fn(uu * renderer.su, vv * renderer.sv).clamp(min=0.0).float()


def ball_press(renderer: Renderer, diameter_mm: float, depth_mm: float, centre_px: tuple[float, float],
               rng: np.random.Generator, new_capture: bool = True) -> Press:
    """A ball of ``diameter_mm`` pressed ``depth_mm`` into the gel at ``centre_px`` (u, v)."""
    rad = diameter_mm / 2
    cx, cy = centre_px[0] * renderer.su, centre_px[1] * renderer.sv

    def cap(x, y):
        q = rad * rad - (x - cx) ** 2 - (y - cy) ** 2
        return torch.sqrt(q.clamp(min=0.0)) - (rad - depth_mm)

    ind = indentation(renderer, cap, renderer.margin_px)
    if new_capture:
        renderer.new_capture(rng)
    image = renderer.render(ind, rng)
    bg = renderer.render(torch.zeros_like(ind), rng)
    m = renderer.margin_px
    height = renderer.gel_surface(ind).numpy().astype(np.float32)
    a_mm = math.sqrt(max(rad * rad - (rad - depth_mm) ** 2, 0.0))
    return Press(image, bg, height, ind[m:m + renderer.h, m:m + renderer.w].numpy(), (float(centre_px[0]), float(centre_px[1])),
                 a_mm / math.sqrt(renderer.su * renderer.sv))


#: (ball diameter mm, press depth mm, centre px) of the presses :func:`sim_calibration` calibrates on
#: (the same set as tools/shape_error.py: three ball sizes, shallow to deep, spread over the view).
CALIBRATION_PRESSES = [(6.0, 0.6, (120, 100)), (6.0, 0.9, (200, 140)), (4.0, 0.5, (90, 160)), (8.0, 1.0, (170, 120)),
                       (6.0, 1.2, (230, 110)), (4.0, 0.8, (160, 80)), (5.0, 0.4, (150, 130)), (8.0, 0.6, (110, 120))]

_CALIBRATIONS: dict = {}


def sim_calibration(options: dict, seed: int = 0):
    """A :class:`tkc.shape.Calibration` of the simulated gel with the optics ``options`` (the
    :class:`~tkc_sim.optics.Renderer` keyword arguments of the run's sensor), from
    :data:`CALIBRATION_PRESSES` rendered with their own generator; built once per process and options.
    The presses are scaled to the image size (their centres are given for 240 x 320)."""
    key = (repr(sorted(options.items())), seed)
    if key not in _CALIBRATIONS:
        from tkc.shape import calibrate

        saved = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            r = Renderer(**options)
            rng = np.random.default_rng([seed, 7])
            ku, kv = r.w / 320.0, r.h / 240.0
            ps = [ball_press(r, d, depth, (c[0] * ku, c[1] * kv), rng, new_capture=(i == 0))
                  for i, (d, depth, c) in enumerate(CALIBRATION_PRESSES)]
        finally:
            torch.set_num_threads(saved)
        bg = ps[0].background
        _CALIBRATIONS[key] = calibrate([(f"sim press {i}", p.image, d) for i, (p, (d, _, _)) in
                                        enumerate(zip(ps, CALIBRATION_PRESSES))], bg, (r.su, r.sv), seed=seed)
        _CALIBRATIONS[key].source = "simulator"
    return _CALIBRATIONS[key]
