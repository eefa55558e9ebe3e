import math

import numpy as np
import pytest

from tkc.eval.metrics import aggregate, d_error, mean_std, summarize, trial_errors, wrap_deg

PRED = np.array([[3.0, 4.0, 179.0], [1.0, 1.0, 10.0], [0.0, -1.0, -5.0]])
TRUTH = np.array([[0.0, 0.0, -179.0], [1.0, 1.0, 10.0], [0.0, 0.0, 0.0]])


def test_trial_errors_are_euclidean_xz_and_wrapped_angle():
    e, a = trial_errors(PRED, TRUTH)
    assert e.tolist() == pytest.approx([5.0, 0.0, 1.0])
    assert a.tolist() == pytest.approx([2.0, 0.0, 5.0])  # 179 vs -179 is 2 degrees apart


def test_eq1_d_error_is_the_mean_euclidean_error():
    assert d_error(PRED, TRUTH) == pytest.approx(2.0)


def test_summary_against_hand_computed_values():
    e, a = trial_errors(PRED, TRUTH)
    s = summarize(e, a, gross_mm=2.0)
    assert s["n"] == 3
    assert s["d_error_mm"] == pytest.approx(2.0)
    assert s["d_error_std_mm"] == pytest.approx(math.sqrt(14 / 3))  # population std of 5, 0, 1
    assert s["median_mm"] == pytest.approx(1.0)
    assert s["p95_mm"] == pytest.approx(4.6)  # linear interpolation: 1 + 0.9 * (5 - 1)
    assert s["max_mm"] == pytest.approx(5.0)
    assert s["gross_failure_rate"] == pytest.approx(1 / 3)
    assert s["angle_error_deg"] == pytest.approx(7 / 3)
    assert s["angle_max_deg"] == pytest.approx(5.0)
    assert summarize(e, a, gross_mm=0.5)["gross_failure_rate"] == pytest.approx(2 / 3)


def test_gross_threshold_is_strictly_above():
    assert summarize([2.0, 2.0001], [0, 0], gross_mm=2.0)["gross_failure_rate"] == pytest.approx(0.5)


def test_empty_and_mismatched_inputs():
    s = summarize([], [])
    assert s["n"] == 0 and math.isnan(s["d_error_mm"])
    with pytest.raises(ValueError):
        trial_errors(np.zeros((2, 3)), np.zeros((3, 3)))


def test_wrap_deg():
    assert wrap_deg([180.0, -180.0, 190.0, 360.0]).tolist() == pytest.approx([-180.0, -180.0, -170.0, 0.0])


def test_seed_aggregation_mean_and_std_ignore_non_numbers():
    rows = [{"success": True, "iterations": 2, "final_error_mm": 0.1},
            {"success": False, "iterations": 6, "final_error_mm": 0.3},
            {"success": "True", "iterations": 4, "final_error_mm": ""}]
    agg = aggregate(rows, ["success", "iterations", "final_error_mm"])
    assert agg["n"] == 3
    assert agg["success_mean"] == pytest.approx(2 / 3)
    assert agg["iterations_mean"] == pytest.approx(4.0)
    assert agg["iterations_std"] == pytest.approx(math.sqrt(8 / 3))
    assert agg["final_error_mm_mean"] == pytest.approx(0.2)
    assert mean_std(["x", None])[2] == 0
