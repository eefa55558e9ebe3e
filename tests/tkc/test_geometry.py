import math

import numpy as np
import pytest

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc.geometry import SensorCalibration, fit_rigid, fit_two_point
from tkc.types import Pose2D


def test_px_mm_round_trip_and_axes():
    c = SensorCalibration(mm_per_px=(0.05, 0.07), center_px=(160, 120), axes=((1, 0), (0, -1)))
    uv = np.array([[160, 120], [170, 120], [160, 100], [3.5, 200.25]])
    xz = c.px_to_mm(uv)
    assert np.allclose(xz[0], [0, 0])
    assert np.allclose(xz[1], [0.5, 0])  # right in the image = +x
    assert np.allclose(xz[2], [0, 1.4])  # up in the image = +z
    assert np.allclose(c.mm_to_px(xz), uv)


def test_calibration_rejects_non_orthonormal_axes_and_unknown_keys():
    with pytest.raises(ConfigError) as e:
        SensorCalibration(axes=((2, 0), (0, 1)))
    assert_says(e, key="sensor.calibration.axes", value=[[2, 0], [0, 1]], allowed="a 2x2 orthonormal matrix")
    with pytest.raises(ConfigError) as e:  # a config: the same rule, in the schema (the one formatter)
        SensorCalibration.from_config({"axes": [[1, 0], [0, 2]]})
    assert_says(e, key="sensor.calibration.axes", value=[[1, 0], [0, 2]], allowed="a 2x2 orthonormal matrix")
    with pytest.raises(ConfigError) as e:
        SensorCalibration.from_config({"mm_per_pix": 0.1})
    assert_says(e, key="sensor.calibration", says=["has no option 'mm_per_pix'", "its options are: mm_per_px,"])
    assert SensorCalibration.from_config({"mm_per_px": 0.1}).mm_per_px == (0.1, 0.1)


@pytest.mark.parametrize("k", [2, 3, 6])
def test_fit_rigid_recovers_transform(k):
    rng = np.random.default_rng(k)
    src = rng.uniform(-8, 8, (k, 2))
    t = Pose2D(1.3, -2.1, 7.5)
    pose, rms = fit_rigid(src, t.apply(src))
    assert abs(pose.x_mm - 1.3) < 1e-9 and abs(pose.z_mm + 2.1) < 1e-9 and abs(pose.theta_deg - 7.5) < 1e-9
    assert rms < 1e-9


def test_fit_rigid_never_returns_a_reflection():
    src = np.array([[-5.0, 0.0], [5.0, 0.0], [0.0, 3.0]])
    mirrored = src * [-1, 1]  # left and right swapped: no rotation explains it
    pose, rms = fit_rigid(src, mirrored)
    m = pose.matrix()[:2, :2]
    assert np.linalg.det(m) > 0
    assert rms > 1.0  # the mismatch shows as residual instead of a fake fit


def test_two_point_matches_paper_formula():
    src = np.array([[-4.0, 3.0], [4.0, 3.0]])
    t = Pose2D(0.5, -1.0, -10.0)
    pose, rms = fit_two_point(src, t.apply(src))
    assert math.isclose(pose.theta_deg, -10.0, abs_tol=1e-9)
    assert np.allclose([pose.x_mm, pose.z_mm], [0.5, -1.0])
    assert rms < 1e-9


def test_pose_compose_inverse():
    a, b = Pose2D(1, 2, 30), Pose2D(-3, 0.5, -45)
    ab = a.compose(b)
    assert np.allclose(ab.apply([[1.0, 1.0]]), a.apply(b.apply([[1.0, 1.0]])))
    ident = a.compose(a.inverse())
    assert abs(ident.x_mm) < 1e-12 and abs(ident.theta_deg) < 1e-12


def test_wrap_deg_wraps_to_minus_180_up_to_180():
    from tkc.geometry import wrap_deg

    assert wrap_deg(190.0) == -170.0 and wrap_deg(-190.0) == 170.0 and wrap_deg(180.0) == -180.0
    assert wrap_deg(np.array([0.0, 359.5, -720.25])).tolist() == [0.0, -0.5, -0.25]
