"""tkc.shape.lut / tkc.shape.mlp: the lookup-table and MLP colour -> slope models beside ``poly``
(fit on simulated ball presses, held-out ball's diameter, the file's model section, old files)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from shape_testing import CALIBRATION, HELD_OUT, MM_PER_PX, calibration, presses

from tkc.errors import ConfigError, InputError
from tkc.testing import assert_says
from tkc.shape import Calibration, calibrate, reconstruct
from tkc.shape.calibration import press_samples
from tkc.shape.lut import LutModel
from tkc.shape.metrics import fit_sphere
from tkc.shape.mlp import MlpModel


def _samples():
    bg, cal, _ = presses()
    rng = np.random.default_rng(0)
    s = [press_samples(p.image, bg, c.circle, c.ball_mm, MM_PER_PX, rng) for p, c in zip(cal, calibration().presses)]
    return tuple(np.concatenate([x[k] for x in s]) for k in range(3))


def _with(model):
    c = calibration()
    return Calibration(model, c.mm_per_px, c.image_size, c.ball_mm, c.background_signature)


def _held_out_gradients(model):
    """The model's slopes against the simulated gel's own inside the held-out balls' inner contact."""
    bg, _, held = presses()
    pred, true = [], []
    for p in held:
        gv, gu = np.gradient(p.height_mm, MM_PER_PX[1], MM_PER_PX[0])
        vv, uu = np.mgrid[0:240, 0:320]
        inner = np.hypot(uu - p.centre_px[0], vv - p.centre_px[1]) < 0.6 * p.contact_radius_px
        idx = np.flatnonzero(inner)
        diff = (p.image.astype(np.float32) - bg.astype(np.float32)).reshape(-1, 3)[idx]
        pred.append(model.predict_factored(diff, idx, 240, 320))
        true.append(np.stack([gu.ravel()[idx], gv.ravel()[idx]], 1))
    return np.concatenate(pred), np.concatenate(true)


def test_the_lookup_table_recovers_held_out_ball_gradients_and_diameters():
    diff, xy, g = _samples()
    lut = LutModel.fit(diff, xy, g)
    pred, true = _held_out_gradients(lut)
    # measured: slope RMS 0.08 against a spread of 0.31 (the poly's 0.05)
    assert np.sqrt(((pred - true) ** 2).sum(1).mean()) < 0.1 < np.sqrt((true ** 2).sum(1).mean())
    bg, _, held = presses()
    for p, (ball, _, _) in zip(held, HELD_OUT):
        d, _ = fit_sphere(reconstruct(p.image, bg, _with(lut)).height_mm, MM_PER_PX)
        assert d == pytest.approx(ball, rel=0.15), (ball, d)


def test_the_lookup_table_is_the_mean_of_its_cube_and_the_nearest_cube_elsewhere():
    diff = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [40.0, 0.0, 0.0]])
    g = np.array([[0.0, 0.0], [0.2, 0.0], [1.0, -1.0]])
    lut = LutModel.fit(diff, np.zeros((3, 2)), g, step=4.0, lo=-128.0, n=64)
    assert lut.predict(np.array([[2.0, 2.0, 2.0]])).tolist() == [[pytest.approx(0.1), 0.0]]  # one cube: the mean
    assert lut.predict(np.array([[100.0, 0.0, 0.0], [-500.0, 0.0, 0.0]])) == pytest.approx(np.array([[1.0, -1.0], [0.1, 0.0]]))


@pytest.mark.slow  # fits an MLP (~3 s of CPU)
def test_the_mlp_recovers_held_out_ball_gradients_and_diameters():
    diff, xy, g = _samples()
    mlp = MlpModel.fit(diff, xy, g, steps=800)  # fewer steps than calibrate's 1500: a cheaper test
    pred, true = _held_out_gradients(mlp)
    assert np.sqrt(((pred - true) ** 2).sum(1).mean()) < 0.1  # measured 0.085 (0.065 with 1500 steps)
    bg, _, held = presses()
    for p, (ball, _, _) in zip(held, HELD_OUT):
        d, _ = fit_sphere(reconstruct(p.image, bg, _with(mlp)).height_mm, MM_PER_PX)
        assert d == pytest.approx(ball, rel=0.15), (ball, d)


@pytest.mark.parametrize("kind", ["lut", "mlp"])
def test_a_calibration_of_each_kind_round_trips_through_its_file(tmp_path, kind, monkeypatch):
    monkeypatch.setattr("tkc.shape.mlp.STEPS", 50)
    bg, cal, held = presses()
    c = calibrate([(f"p{i}.png", p.image, d) for i, (p, (d, _, _)) in enumerate(zip(cal, CALIBRATION))], bg, MM_PER_PX,
                  model=kind)
    c.save(tmp_path / "gel.json")
    assert json.loads((tmp_path / "gel.json").read_text())["model"]["kind"] == kind
    back = Calibration.load(tmp_path / "gel.json")
    assert type(back.model) is type(c.model)
    a = reconstruct(held[0].image, bg, c).height_mm
    b = reconstruct(held[0].image, bg, back).height_mm
    assert np.abs(a - b).max() < 1e-4 and a.max() > 0.1  # a press (0.7 mm deep), not a flat frame


def test_an_old_poly_file_still_loads(tmp_path):
    # the model section exactly as tkc before the lut and mlp kinds wrote it
    d = calibration().as_dict()
    assert set(d["model"]) == {"kind", "colour_degree", "position_degree", "coef"} and d["model"]["kind"] == "poly"
    (tmp_path / "gel.json").write_text(json.dumps(d))
    bg, _, held = presses()
    a = reconstruct(held[0].image, bg, Calibration.load(tmp_path / "gel.json")).height_mm
    assert np.abs(a - reconstruct(held[0].image, bg, calibration()).height_mm).max() < 1e-5


def _lut_dict():
    return {"kind": "lut", "step": 4.0, "lo": -128.0, "n": 64, "cells": [0, 5], "values": [[0.0, 0.0], [0.1, 0.2]]}


def _mlp_dict():
    return {"kind": "mlp", "layers": [{"weight": [[0.0] * 4] * 5, "bias": [0.0] * 4},
                                      {"weight": [[0.0] * 2] * 4, "bias": [0.0] * 2}]}


@pytest.mark.parametrize("model,expected", [
    ({"kind": "spline"}, "unknown model kind 'spline', this tkc reads lut, mlp, poly"),
    ({**_lut_dict(), "values": [[0.0, 0.0]]}, "lookup cells of shape (2,) and values of shape (1, 2)"),
    ({**_lut_dict(), "cells": [0, 64 ** 3]}, "expected M distinct cells in 0..262143"),
    ({**_lut_dict(), "values": [[0.0, float("nan")], [0.0, 0.0]]}, "finite values"),
    ({**_lut_dict(), "step": 0}, "a lookup table of step 0.0"),
    ({k: v for k, v in _lut_dict().items() if k != "cells"}, "KeyError"),
    ({**_mlp_dict(), "layers": [{"weight": [[0.0] * 4] * 3, "bias": [0.0] * 4}]}, "MLP layers of shapes"),
    ({"kind": "mlp", "layers": [{"weight": [[0.0] * 3] * 5, "bias": [0.0] * 3}]}, "2 outputs"),
    ({"kind": "mlp", "layers": "none"}, "is damaged"),
])
def test_a_damaged_or_unknown_model_section_is_one_sentence(tmp_path, model, expected):
    d = calibration().as_dict()
    d["model"] = model
    (tmp_path / "gel.json").write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        Calibration.load(tmp_path / "gel.json")
    msg = str(e.value)
    assert "is damaged" in msg and expected in msg and msg.endswith("re-create it with 'tkc shape calibrate'")
    assert "\n" not in msg


def test_an_unknown_model_kind_to_calibrate_is_one_sentence():
    bg, cal, _ = presses()
    with pytest.raises(ConfigError) as e:
        calibrate([("p.png", cal[0].image, 6.0)], bg, MM_PER_PX, model="spline")
    assert_says(e, value="'spline'", allowed="one of: lut, mlp, poly", says="unknown gel model")
