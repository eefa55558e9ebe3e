"""tkc.shape.model: the polynomial colour -> slope model (features, fit, the fast predictions, serialisation)."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.shape.model import PolyModel, features, positions
from tkc.testing import assert_says


def test_features_count_is_colour_monomials_times_position_monomials():
    f = features(np.zeros((5, 3)), np.zeros((5, 2)), colour_degree=2, position_degree=1)
    assert f.shape == (5, 10 * 3)  # 1 + 3 + 6 colour monomials, 1 + 2 position monomials
    assert f.dtype == np.float64


def test_features_of_degree_one_are_the_constant_and_the_scaled_colour():
    f = features(np.array([[64.0, 128.0, -64.0]]), np.array([[0.5, -0.5]]), 1, 0)
    assert f.tolist() == [[1.0, 1.0, 2.0, -1.0]]


def test_positions_span_minus_one_to_one_row_major():
    xy = positions(2, 3)
    assert xy.tolist() == [[-1, -1], [0, -1], [1, -1], [-1, 1], [0, 1], [1, 1]]
    assert positions(1, 1).tolist() == [[-1, -1]]  # no division by zero


def _data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    diff = rng.uniform(-60, 60, (n, 3))
    xy = rng.uniform(-1, 1, (n, 2))
    d = diff / 64
    grad = np.stack([0.3 * d[:, 0] - 0.2 * d[:, 1] * xy[:, 0], 0.1 + 0.5 * d[:, 2] ** 2], 1)
    return diff, xy, grad


def test_fit_reproduces_a_polynomial_within_its_degree():
    diff, xy, grad = _data()
    m = PolyModel.fit(diff, xy, grad, colour_degree=2, position_degree=1, ridge=1e-10)
    assert m.predict(diff, xy) == pytest.approx(grad, abs=1e-6)
    assert m.predict(np.zeros((0, 3)), np.zeros((0, 2))).shape == (0, 2)


def test_frame_predictions_equal_predict():
    h, w = 6, 7
    rng = np.random.default_rng(1)
    diff, xy, grad = _data()
    m = PolyModel.fit(diff, xy, grad, colour_degree=3, position_degree=2)
    frame_diff = rng.uniform(-60, 60, (h * w, 3))
    ref = m.predict(frame_diff, positions(h, w))
    assert m.predict_frame(frame_diff, np.arange(h * w), h, w) == pytest.approx(ref, abs=1e-4)
    assert m.predict_factored(frame_diff, np.arange(h * w), h, w) == pytest.approx(ref, abs=1e-4)
    idx = np.array([0, 5, 41])
    assert m.predict_frame(frame_diff[idx], idx, h, w) == pytest.approx(ref[idx], abs=1e-4)
    assert m.predict_factored(frame_diff[idx], idx, h, w) == pytest.approx(ref[idx], abs=1e-4)


def test_as_dict_round_trips():
    diff, xy, grad = _data()
    m = PolyModel.fit(diff, xy, grad, colour_degree=2, position_degree=2)
    d = m.as_dict()
    assert d["kind"] == "poly"
    back = PolyModel.from_dict(d)
    assert (back.colour_degree, back.position_degree) == (2, 2)
    assert back.coef == pytest.approx(m.coef, abs=1e-8)


def test_from_dict_refuses_coefficients_of_the_wrong_shape_or_not_finite():
    with pytest.raises(ValueError) as e:
        PolyModel.from_dict({"colour_degree": 1, "position_degree": 0, "coef": [[0, 0]] * 3})
    assert_says(e, says=["coefficients of shape (3, 2)", "expected (4, 2), finite"])
    with pytest.raises(ValueError, match="finite"):
        PolyModel.from_dict({"colour_degree": 1, "position_degree": 0, "coef": [[0, 0]] * 3 + [[float("nan"), 0]]})
