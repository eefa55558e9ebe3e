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
