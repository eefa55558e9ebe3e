"""Calibration on the real GelSight Mini ball presses of ../shared/data/gelsight_mini/gelslam
(6.31 mm and 9.5 mm balls), reconstructing held-out presses of the same balls."""
from __future__ import annotations

import re

import numpy as np
import pytest
from tkc_testing import SHARED

from tkc.demo import read_image
from tkc.shape import calibrate, reconstruct
from tkc.shape.calibration import in_view
from tkc.shape.circles import find_circle
from tkc.shape.metrics import fit_sphere

GELSLAM = SHARED / "data" / "gelsight_mini" / "gelslam"
MM_PER_PX = (0.0634, 0.0634)  # the vendor's figure for the Mini at 240x320

pytestmark = [pytest.mark.slow,  # calibrates on 24 real presses (~10 s)
              pytest.mark.skipif(not GELSLAM.is_dir(), reason=f"the shared real presses are not at {GELSLAM}")]


def _presses():
    files = sorted(GELSLAM.glob("ball*mm_*.png"), key=lambda f: (f.name.split("mm_")[0], int(re.search(r"_(\d+)", f.name)[1])))
    return [(f.name, read_image(f), float(re.search(r"ball([\d.]+)mm", f.name)[1])) for f in files]


def test_real_presses_calibrate_and_held_out_presses_give_the_ball():
    bg = read_image(GELSLAM / "background.png")
    presses = _presses()
    train = [p for i, p in enumerate(presses) if i % 3 != 2]
    test = [p for i, p in enumerate(presses) if i % 3 == 2]
    calib = calibrate(train, bg, MM_PER_PX)
    assert sum(p.circle is not None for p in calib.presses) >= 0.8 * len(train)
    errors = []
    for name, img, ball in test:
        c, _ = find_circle(img, bg)
        if in_view(c, img.shape[:2]) < 0.99:  # the sphere fit needs the whole cap in view
            continue
        d, _ = fit_sphere(reconstruct(img, bg, calib).height_mm, MM_PER_PX)
        errors.append(d / ball - 1)
    assert len(errors) >= 6
    # measured: median |error| 8.5 %, the worst 37 % (a press 7 px from the right border)
    assert np.median(np.abs(errors)) < 0.12, np.round(errors, 3)
