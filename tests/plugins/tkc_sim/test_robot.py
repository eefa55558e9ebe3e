"""tkc_sim.robot: the simulated gripper's trials, moves and ground truth, and its one-sentence option errors."""
from __future__ import annotations

import pytest

from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext, build
from tkc.testing import assert_says
from tkc.types import Pose2D

EXACT = {"regrasp_noise": {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}}
BLOCK = {"kind": "block", "width_mm": 18.0, "height_mm": 30.0, "top_mm": 3.5}


def _robot(**options):
    """The registered ``sim`` robot alone on its world (no sensor: nothing is rendered)."""
    ctx = BuildContext(task={"name": "t", "object": dict(BLOCK)}, seed=0, calibration=SensorCalibration())
    return build("robot", {"name": "sim", **options}, ctx)


def test_a_fixed_offset_starts_every_trial_exactly_there():
    r = _robot(**{"fixed_offset": {"x_mm": 1.5, "z_mm": -2.0, "theta_deg": 3.0}})
    for _ in range(2):
        r.start_trial()
        p = r.true_offset()
        assert (p.x_mm, p.z_mm, p.theta_deg) == pytest.approx((1.5, -2.0, 3.0), abs=1e-9)  # exact: no re-grasp error at a trial's start


def test_random_start_offsets_stay_in_the_half_ranges():
    r = _robot(**{"initial_offset": {"x_mm": 1.0, "z_mm": 0.5, "theta_deg": 0.0}})
    for _ in range(20):
        r.start_trial()
        p = r.true_offset()
        assert abs(p.x_mm) <= 1.0 and abs(p.z_mm) <= 0.5 and p.theta_deg == 0.0


def test_the_demonstration_is_the_zero_offset_untilted():
    r = _robot(**{"press_tilt_deg": {"x_deg": 2.0, "z_deg": -1.0}})
    r.start_trial()
    assert r.world.tilt_deg == (2.0, -1.0)
    r.go_to_demonstration()
    assert r.true_offset() == Pose2D() and r.world.tilt_deg == (0.0, 0.0)
    t = r.true_press()
    assert set(t) == {"true_press_depth_mm", "true_tilt_x_deg", "true_tilt_z_deg"}
    assert (t["true_tilt_x_deg"], t["true_tilt_z_deg"]) == (0.0, 0.0) and t["true_press_depth_mm"] > 0


def test_moves_are_recorded_and_undo_the_offset():
    r = _robot(**{**EXACT, "fixed_offset": {"x_mm": 1.0, "z_mm": 0.5, "theta_deg": 0.0}})
    r.start_trial()
    cmd = r.true_offset().inverse()
    r.release()
    r.move_relative(cmd)
    r.grasp(r.gripper_width_mm())
    assert r.commands == [cmd]
    p = r.true_offset()
    assert abs(p.x_mm) < 1e-9 and abs(p.z_mm) < 1e-9


def test_a_single_press_depth_is_every_grasps_depth():
    r = _robot(**{"press_depth_mm": 0.5})
    assert r.world.press_depth_range_mm == (0.5, 0.5)


def test_a_press_depth_range_upside_down_is_one_sentence():
    with pytest.raises(ConfigError) as e:
        _robot(press_depth_mm=[0.6, 0.4])
    assert_says(e, key="robot.press_depth_mm", value=[0.6, 0.4], allowed="[min, max] with 0 < min <= max")


def test_only_the_sensor_of_its_own_world_observes_the_truth(rig):
    s, r = rig()
    other = _robot()  # another run's world
    assert r.observed_by(s) and not other.observed_by(s) and not r.observed_by(object())


def test_a_nominal_width_overrides_the_objects_thickness():
    r = _robot(**{"width_mm": 12.5, "width_std_mm": 0.0})
    r.start_trial()
    assert r.gripper_width_mm() == pytest.approx(12.5)
