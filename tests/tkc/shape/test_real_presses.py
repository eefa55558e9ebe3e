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

pytestmark = [pytest.mark.slow,  # calibrates three times on 23-24 real presses (~30 s)
              pytest.mark.skipif(not GELSLAM.is_dir(), reason=f"the shared real presses are not at {GELSLAM}")]


def _presses():
    files = sorted(GELSLAM.glob("ball*mm_*.png"), key=lambda f: (f.name.split("mm_")[0], int(re.search(r"_(\d+)", f.name)[1])))
    return [(f.name, read_image(f), float(re.search(r"ball([\d.]+)mm", f.name)[1])) for f in files]


def _held_out_errors(**options) -> list[float]:
    bg = read_image(GELSLAM / "background.png")
    presses = _presses()
    errors = []
    for fold in range(3):
        calib = calibrate([p for i, p in enumerate(presses) if i % 3 != fold], bg, MM_PER_PX, balance=True, **options)
        for name, img, ball in (p for i, p in enumerate(presses) if i % 3 == fold):
            c, _ = find_circle(img, bg)
            if in_view(c, img.shape[:2]) >= 0.99:
                errors.append(fit_sphere(reconstruct(img, bg, calib).height_mm, MM_PER_PX)[0] / ball - 1)
    return errors


def test_the_height_gain_brings_held_out_real_spheres_closer_to_their_ball():
    # measured: median |error| 4.5 % -> 3.8 %, within 5 %: 13 -> 15 of 24 (tools/real_presses.py --height-gain)
    plain, gained = np.abs(_held_out_errors()), np.abs(_held_out_errors(height_gain=True))
    assert len(plain) == len(gained) >= 20
    assert np.median(gained) < np.median(plain) and np.mean(gained < 0.05) > np.mean(plain < 0.05)


def test_real_presses_calibrate_and_held_out_presses_give_the_ball():
    # three folds: every press is held out once, calibrated on the other two thirds (balanced:
    # presses near a border weigh as much as the middle's)
    bg = read_image(GELSLAM / "background.png")
    presses = _presses()
    errors = []
    for fold in range(3):
        train = [p for i, p in enumerate(presses) if i % 3 != fold]
        calib = calibrate(train, bg, MM_PER_PX, balance=True)
        assert sum(p.circle is not None for p in calib.presses) >= 0.8 * len(train)
        for name, img, ball in (p for i, p in enumerate(presses) if i % 3 == fold):
            c, _ = find_circle(img, bg)
            if in_view(c, img.shape[:2]) < 0.99:  # the sphere fit needs the whole cap in view
                continue
            d, _ = fit_sphere(reconstruct(img, bg, calib).height_mm, MM_PER_PX)
            errors.append(d / ball - 1)
    assert len(errors) >= 20
    # measured: median |error| 4.5 % (5.9 % unbalanced), 13 of 24 within 5 %; the worst +45 % and
    # +33 %: presses 30-50 px from the right border, where the model's slopes read 0.85 of the sphere's
    assert np.median(np.abs(errors)) < 0.05, np.round(errors, 3)
    assert np.mean(np.abs(errors) < 0.05) >= 0.5, np.round(errors, 3)
