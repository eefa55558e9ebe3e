"""The franka adapter at the franky boundary: bounds, errors, grasp checks, dry run."""
import sys

import numpy as np
import pytest

from tkc.errors import ConfigError, HardwareError, SafetyError
from tkc.testing import assert_says
from tkc.types import Pose2D
from tkc_franka import robot as robot_mod
from tkc_franka.robot import FrankaRobot

from . import fake_franky


@pytest.fixture
def world(monkeypatch):
    w = fake_franky.World()
    monkeypatch.setattr(robot_mod, "load_franky", lambda: fake_franky.module(w))
    return w


def make(**kw) -> FrankaRobot:
    kw.setdefault("ip", "10.0.0.2")  # never contacted: the fake module answers
    r = FrankaRobot(**kw)
    r.connect()
    return r


def test_connect_applies_dynamics_factor_and_no_realtime(world):
    r = make(relative_dynamics_factor=0.07)
    assert r._robot.relative_dynamics_factor == 0.07
    assert ("connect", "10.0.0.2", "ignore") in world.calls


def test_moves_in_the_ee_frame_through_the_mapping_and_read_back(world):
    r = make(x_axis="+y", z_axis="-x")
    r.set_reference()
    r.move_relative(Pose2D(2.0, 1.0, 0.0))
    assert np.allclose(world.pose[:3, 3], [0.5 - 0.001, 0.002, 0.4])
    r.move_relative(Pose2D(0.0, 0.0, 10.0))
    off = r.plane_offset()
    assert (off.x_mm, off.z_mm, off.theta_deg) == pytest.approx((2.0, 1.0, 10.0), abs=1e-9)


def test_reflex_stops_recovers_once_and_raises(world):
    r = make()
    world.fail_moves = 1
    with pytest.raises(HardwareError, match="reflex.*stopped and its error cleared"):
        r.move_relative(Pose2D(1.0, 0.0, 0.0))
    assert world.calls[-3:] == ["move", "stop", "recover"]


def test_failed_recovery_says_so(world):
    r = make()
    world.fail_moves, world.recover_ok = 1, False
    with pytest.raises(HardwareError, match="recovery FAILED"):
        r.move_relative(Pose2D(1.0, 0.0, 0.0))
    assert world.calls.count("recover") == 1


def test_grasp_passes_width_force_epsilon_and_checks_success(world):
    r = make(grasp_force_n=15.0, epsilon_inner_mm=2.0, epsilon_outer_mm=3.0)
    world.object_width_m = 0.030
    r.grasp(31.0)
    assert ("grasp", 0.031, 15.0, 0.002, 0.003) in world.calls
    assert r.gripper_width_mm() == pytest.approx(30.0)
    world.object_width_m = 0.0  # the object slipped out: fingers close completely
    with pytest.raises(HardwareError) as e:
        r.grasp(31.0)
    assert_says(e, says=["did not grasp the object at 31.0 mm", "fingers at 0.0 mm"])


def test_hanging_gripper_times_out_and_is_stopped(world):
    r = make(gripper_timeout_s=0.1)
    world.gripper_hangs = True
    with pytest.raises(HardwareError, match="did not finish"):
        r.grasp(30.0)
    assert "gripper_stop" in world.calls


def test_release_opens_fully_or_to_a_margin(world):
    r = make()
    r.release()
    assert world.calls[-1] == "open"
    r2 = make(release_margin_mm=8.0)
    r2.grasp(30.0)
    r2.release()
    assert world.calls[-1] == ("move_gripper", 0.038)


def test_connection_errors_are_one_sentence(world):
    world.connect_error = fake_franky.NetworkException("Connection timeout")
    with pytest.raises(HardwareError) as e:
        make()
    assert_says(e, value="10.0.0.2", says=["could not connect to the Franka", "FCI"])
    world.connect_error = fake_franky.IncompatibleVersionException("server version 5, library 10")
    with pytest.raises(HardwareError, match="libfranka 0.9.2"):
        make()


def test_step_total_and_workspace_bounds_refuse_before_moving(world):
    r = make(max_step_mm=3.0, max_total_mm=5.0, max_total_deg=20.0,
             workspace_min_m=[0.3, -0.2, 0.399], workspace_max_m=[0.7, 0.2, 0.6], x_axis="+y", z_axis="+z")
    with pytest.raises(SafetyError, match="step of 4.00 mm"):
        r.move_relative(Pose2D(4.0, 0.0, 0.0))
    r.move_relative(Pose2D(3.0, 0.0, 0.0))
    with pytest.raises(SafetyError, match="from the start pose"):
        r.move_relative(Pose2D(3.0, 0.0, 0.0))
    with pytest.raises(SafetyError, match="workspace box"):
        r.move_relative(Pose2D(0.0, -2.0, 0.0))  # z below 0.399 m
    assert world.calls.count("move") == 1


def test_dry_run_without_a_robot_logs_and_tracks_a_virtual_pose(monkeypatch):
    def no_franky():
        raise AssertionError("a dry run without ip must not load franky")

    monkeypatch.setattr(robot_mod, "load_franky", no_franky)
    r = FrankaRobot(ip=None, dry_run=True)
    r.connect()
    r.set_reference()
    r.move_relative(Pose2D(1.0, 2.0, 5.0))
    r.release()
    r.grasp(25.0)
    assert [c[0] for c in r.commands] == ["move", "release", "grasp"]
    off = r.plane_offset()
    assert (off.x_mm, off.z_mm, off.theta_deg) == pytest.approx((1.0, 2.0, 5.0))
    assert r.gripper_width_mm() == 25.0


def test_dry_run_with_a_robot_reads_state_but_sends_no_motion(world):
    r = make(dry_run=True)
    r.move_relative(Pose2D(1.0, 0.0, 0.0))
    r.grasp(30.0)
    r.release()
    assert not any(c == "move" or c == "open" or (isinstance(c, tuple) and c[0] == "grasp") for c in world.calls)


def test_missing_franky_is_a_config_error_with_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "franky", None)
    with pytest.raises(ConfigError) as e:
        FrankaRobot(ip="10.0.0.2").connect()
    assert_says(e, says=["pip install franky-control", "libfranka 0.9.2"])


def test_bad_options():
    with pytest.raises(ConfigError, match="robot.ip"):
        FrankaRobot(ip=None)
    with pytest.raises(ConfigError, match="relative_dynamics_factor"):
        FrankaRobot(relative_dynamics_factor=1.5)
    assert FrankaRobot.is_hardware is True
