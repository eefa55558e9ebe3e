import math

import numpy as np
import pytest

from tkc.errors import ConfigError
from tkc.types import Pose2D
from tkc_franka.mapping import PlaneMapping, as_box, parse_axis, rotation_angle_deg


def test_axes_parse_and_default_rotation_axis_is_x_cross_z():
    m = PlaneMapping.from_config("+y", "+z")
    assert np.allclose(m.a, [0, 1, 0]) and np.allclose(m.b, [0, 0, 1]) and np.allclose(m.n, [1, 0, 0])
    assert np.allclose(parse_axis([0, 0, -2], "t"), [0, 0, -1])


def test_translation_goes_to_the_mapped_ee_axes_in_metres():
    m = PlaneMapping.from_config("-x", "+z")
    rel = m.to_ee(Pose2D(2.0, 3.0, 0.0))
    assert np.allclose(rel[:3, 3], [-0.002, 0.0, 0.003]) and np.allclose(rel[:3, :3], np.eye(3))


def test_plane_rotation_turns_x_axis_towards_z_axis():
    m = PlaneMapping.from_config("+y", "+z")
    r = m.to_ee(Pose2D(0, 0, 90.0))[:3, :3]
    assert np.allclose(r @ m.a, m.b, atol=1e-12)
    # a reversed rotation axis is allowed and keeps the plane's sense of rotation
    m2 = PlaneMapping.from_config("+y", "+z", rotation_axis="-x")
    assert np.allclose(m2.to_ee(Pose2D(0, 0, 90.0))[:3, :3] @ m2.a, m2.b, atol=1e-12)


@pytest.mark.parametrize("axes", [("+y", "+z"), ("+x", "-y"), ("-z", "+x")])
def test_round_trip_pose_to_ee_and_back(axes):
    m = PlaneMapping.from_config(*axes)
    p = Pose2D(1.5, -2.5, 7.0)
    q = m.from_ee(m.to_ee(p))
    assert (q.x_mm, q.z_mm, q.theta_deg) == pytest.approx((1.5, -2.5, 7.0), abs=1e-9)


def test_bad_axes_are_config_errors():
    with pytest.raises(ConfigError, match="orthogonal"):
        PlaneMapping.from_config("+y", "-y")
    with pytest.raises(ConfigError, match="one of"):
        PlaneMapping.from_config("up", "+z")
    with pytest.raises(ConfigError, match="perpendicular"):
        PlaneMapping.from_config("+y", "+z", rotation_axis="+y")
    with pytest.raises(ConfigError, match="below"):
        as_box([0, 0, 0], [1, -1, 1])
    with pytest.raises(ConfigError, match="both"):
        as_box([0, 0, 0], None)


def test_rotation_angle():
    m = PlaneMapping.from_config("+y", "+z")
    assert rotation_angle_deg(m.to_ee(Pose2D(0, 0, -33.0))[:3, :3]) == pytest.approx(33.0)
    assert math.isclose(rotation_angle_deg(np.eye(3)), 0.0, abs_tol=1e-6)
