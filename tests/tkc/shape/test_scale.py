"""The calibration's height gain (tkc.shape.scale): measured on the calibration's own presses."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from shape_testing import CALIBRATION, MM_PER_PX, calibration, presses

from tkc.errors import InputError
from tkc.shape import Calibration, calibrate, reconstruct
from tkc.shape.metrics import fit_sphere
from tkc.shape.scale import GAIN_RANGE, press_gain, with_height_gain


def _cap(ball_mm: float, depth_mm: float, shape=(240, 320)) -> np.ndarray:
    """The exact height map (mm) of a ball pressed ``depth_mm`` into a flat gel at the view's centre."""
    vv, uu = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    r2 = ((uu - shape[1] / 2) * MM_PER_PX[0]) ** 2 + ((vv - shape[0] / 2) * MM_PER_PX[1]) ** 2
    rad = ball_mm / 2
    return np.maximum(np.sqrt(np.maximum(rad * rad - r2, 0.0)) - (rad - depth_mm), 0.0)


@pytest.mark.parametrize("scale", [0.8, 0.95, 1.1])
def test_press_gain_undoes_a_known_scale_of_a_ball_cap(scale):
    h = _cap(6.0, 0.8)
    assert fit_sphere(h, MM_PER_PX)[0] == pytest.approx(6.0, rel=1e-3)  # the exact cap is the ball
    assert press_gain(scale * h, 6.0, MM_PER_PX) == pytest.approx(1 / scale, rel=5e-3)


def _named():
    bg, cal, _ = presses()
    return bg, [(f"press{i}.png", p.image, d) for i, (p, (d, _, _)) in enumerate(zip(cal, CALIBRATION))]


def test_the_gain_scales_every_slope_and_is_recorded():
    bg, named = _named()
    plain = calibration()
    gained = with_height_gain(plain, named, bg)
    g = gained.height_gain
    assert plain.height_gain == 1.0 and GAIN_RANGE[0] <= g <= GAIN_RANGE[1] and g != 1.0
    assert gained.fit["height_gain"] == pytest.approx(g, abs=1e-4) and gained.fit["height_gain_presses"] >= 4
    img = presses()[1][1].image
    a, b = reconstruct(img, bg, plain).height_mm, reconstruct(img, bg, gained).height_mm
    assert np.allclose(b, g * a, atol=1e-5)
    # the calibration's own presses: their spheres' median diameter is the ball's once the gain is on
    ratio = lambda c: np.median([fit_sphere(reconstruct(im, bg, c).height_mm, MM_PER_PX)[0] / d for _, im, d in named])
    assert abs(ratio(gained) - 1) < abs(ratio(plain) - 1)


def test_calibrate_measures_the_gain_only_when_asked():
    bg, named = _named()
    assert calibrate(named, bg, MM_PER_PX).height_gain == 1.0
    assert calibrate(named, bg, MM_PER_PX, height_gain=True).height_gain == pytest.approx(
        with_height_gain(calibration(), named, bg).height_gain, abs=1e-6)


def test_no_press_wholly_in_view_keeps_a_gain_of_one_and_says_why():
    bg, _ = _named()
    cal = with_height_gain(calibration(), [], bg)
    assert cal.height_gain == 1.0 and "no press wholly in view" in cal.fit["height_gain_note"]


def test_presses_other_than_the_fitted_ones_are_refused():
    bg, named = _named()
    with pytest.raises(ValueError, match="the calibration was fitted on 6"):
        with_height_gain(calibration(), named[:2], bg)


def test_the_gain_round_trips_and_a_file_without_it_reads_as_one(tmp_path):
    bg, named = _named()
    cal = with_height_gain(calibration(), named, bg)
    cal.save(tmp_path / "gel.json")
    assert Calibration.load(tmp_path / "gel.json").height_gain == pytest.approx(cal.height_gain)
    d = json.loads((tmp_path / "gel.json").read_text())
    del d["height_gain"]  # a file written before the gain existed
    (tmp_path / "old.json").write_text(json.dumps(d))
    assert Calibration.load(tmp_path / "old.json").height_gain == 1.0


@pytest.mark.parametrize("bad", [0, -1.0, math.inf, "x"])
def test_a_bad_gain_in_the_file_is_one_sentence(tmp_path, bad):
    d = calibration().as_dict()
    d["height_gain"] = bad
    (tmp_path / "gel.json").write_text(json.dumps(d).replace("Infinity", "1e999"))
    with pytest.raises(InputError) as e:
        Calibration.load(tmp_path / "gel.json")
    assert "is damaged" in str(e.value) and "tkc shape calibrate" in str(e.value) and "\n" not in str(e.value)
