"""The calibration fit on synthetic keypoint motion with a known mounting."""
import numpy as np
import pytest

from tkc.errors import InputError
from tkc.geometry import SensorCalibration
from tkc.types import Pose2D
from tkc_hwtools.calibration_fit import Observation, calibration_moves, fit_calibration, predict

GOAL = np.array([[60.0, 50.0], [250.0, 70.0], [120.0, 180.0], [270.0, 200.0], [160.0, 120.0]])


def observe(truth: SensorCalibration, offsets, noise_px=0.0, seed=0, outlier=False):
    rng = np.random.default_rng(seed)
    obs = []
    for i, o in enumerate(offsets):
        ob = Observation(o, GOAL.copy(), np.zeros_like(GOAL))
        cur = predict(truth, ob) + rng.normal(0, noise_px, GOAL.shape)
        if outlier and i == 1:
            cur[2] += [40.0, -30.0]  # one wrong match
        ob.current_uv = cur
        obs.append(ob)
    return obs


@pytest.mark.parametrize("axes", [((1, 0), (0, -1)), ((-1, 0), (0, -1)), ((0, 1), (1, 0)), ((0, -1), (1, 0))])
def test_recovers_scale_axes_and_centre_for_flipped_and_rotated_mountings(axes):
    truth = SensorCalibration(mm_per_px=(0.07, 0.06), center_px=(150.0, 125.0), axes=axes)
    fit = fit_calibration(observe(truth, calibration_moves(1.5, 5.0), noise_px=0.2), (240, 320))
    c = fit.calibration
    assert np.allclose(c.axes, axes) and fit.snapped
    assert c.mm_per_px == pytest.approx((0.07, 0.06), rel=0.02)
    assert c.center_px == pytest.approx((150.0, 125.0), abs=4.0)
    assert fit.rms_px < 0.5


def test_an_outlier_match_is_dropped():
    truth = SensorCalibration(mm_per_px=(0.0634, 0.0634), center_px=(159.5, 119.5))
    fit = fit_calibration(observe(truth, calibration_moves(1.5, 5.0), outlier=True), (240, 320))
    assert fit.dropped == 1
    assert fit.calibration.mm_per_px == pytest.approx((0.0634, 0.0634), rel=1e-6)
    assert fit.rms_px < 1e-6


def test_non_axis_aligned_mounting_is_kept_when_not_snappable():
    a = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])  # 28.6 deg
    truth = SensorCalibration(mm_per_px=(0.065, 0.065), center_px=(160.0, 120.0), axes=tuple(map(tuple, a)))
    fit = fit_calibration(observe(truth, calibration_moves(1.0, 4.0)), (240, 320))
    assert not fit.snapped and np.allclose(fit.calibration.axes, a, atol=1e-6)


def test_not_enough_motion_is_an_input_error():
    truth = SensorCalibration()
    with pytest.raises(InputError, match="two pure translations"):
        fit_calibration(observe(truth, [Pose2D(1, 0, 0)]), (240, 320))
    with pytest.raises(InputError, match="one direction"):
        fit_calibration(observe(truth, [Pose2D(1, 0, 0), Pose2D(-1, 0, 0)]), (240, 320))
    still = observe(truth, [Pose2D(1, 0, 0), Pose2D(0, 1, 0)])
    for o in still:
        o.current_uv = o.goal_uv.copy()
    with pytest.raises(InputError, match="did not move"):
        fit_calibration(still, (240, 320))
