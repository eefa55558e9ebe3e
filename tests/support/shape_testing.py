"""Simulated ball presses with exact truth, shared by the shape tests (rendered once per session)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

MM_PER_PX = (0.0634, 0.0634)
#: (ball diameter mm, press depth mm, centre px) of the calibration presses and the held-out ones.
CALIBRATION = [(6.0, 0.6, (120, 100)), (6.0, 0.9, (200, 140)), (4.0, 0.5, (90, 160)), (8.0, 1.0, (170, 120)),
               (6.0, 1.2, (230, 110)), (4.0, 0.8, (160, 80))]
HELD_OUT = [(5.0, 0.7, (150, 120)), (7.0, 0.9, (180, 110)), (4.5, 0.6, (110, 130))]


@lru_cache(maxsize=1)
def renderer():
    import torch
    from tkc_sim.optics import Renderer

    torch.set_num_threads(1)
    return Renderer((240, 320), MM_PER_PX)


@lru_cache(maxsize=1)
def presses():
    """``(background, calibration presses, held-out presses)`` (:class:`tkc_sim.presses.Press`)."""
    from tkc_sim.presses import ball_press

    r = renderer()
    rng = np.random.default_rng(0)
    cal = [ball_press(r, d, depth, c, rng, new_capture=(i == 0)) for i, (d, depth, c) in enumerate(CALIBRATION)]
    held = [ball_press(r, d, depth, c, rng, new_capture=False) for d, depth, c in HELD_OUT]
    return cal[0].background, cal, held


@lru_cache(maxsize=1)
def calibration():
    from tkc.shape import calibrate

    bg, cal, _ = presses()
    return calibrate([(f"press{i}.png", p.image, d) for i, (p, (d, _, _)) in enumerate(zip(cal, CALIBRATION))], bg, MM_PER_PX)


@lru_cache(maxsize=1)
def run_calibration():
    """The gel calibration a simulated run uses: the 8 presses of :data:`tkc_sim.presses.CALIBRATION_PRESSES`
    (4-8 mm balls, 0.4-1.2 mm deep) rendered with this module's renderer."""
    from tkc.shape import calibrate
    from tkc_sim.presses import CALIBRATION_PRESSES, ball_press

    r = renderer()
    rng = np.random.default_rng(0)
    ps = [ball_press(r, d, depth, c, rng, new_capture=(i == 0)) for i, (d, depth, c) in enumerate(CALIBRATION_PRESSES)]
    return calibrate([(f"press{i}.png", p.image, d) for i, (p, (d, _, _)) in enumerate(zip(ps, CALIBRATION_PRESSES))],
                     ps[0].background, MM_PER_PX)
