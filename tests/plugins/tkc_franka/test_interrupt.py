"""Ctrl-C while the Franka moves or grasps: the arm (or gripper) is stopped before the run ends.
At the franky boundary (fake_franky); tests/tkc/test_faults.py covers the closed loop."""
import pytest

from tkc.types import Pose2D
from tkc_franka import robot as robot_mod
from tkc_franka.robot import FrankaRobot

from . import fake_franky


@pytest.fixture
def world(monkeypatch):
    w = fake_franky.World()
    monkeypatch.setattr(robot_mod, "load_franky", lambda: fake_franky.module(w))
    return w


def test_ctrl_c_while_the_arm_moves_stops_it(world, monkeypatch):
    def interrupted_join(self, timeout=None):  # the user presses Ctrl-C while waiting for the motion
        raise KeyboardInterrupt

    monkeypatch.setattr(fake_franky.FakeArm, "join_motion", interrupted_join)
    r = FrankaRobot(ip="10.0.0.2")
    with pytest.raises(KeyboardInterrupt):
        with r:
            r.move_relative(Pose2D(1.0, 0.0, 0.0))
    assert world.calls[-3:] == ["move", "stop", "recover"]
    assert not r._connected


def test_ctrl_c_while_the_gripper_closes_stops_it(world, monkeypatch):
    class Hanging(fake_franky.Future):
        def wait(self, timeout=None):
            raise KeyboardInterrupt

    orig = fake_franky.FakeGripper.grasp_async
    monkeypatch.setattr(fake_franky.FakeGripper, "grasp_async",
                        lambda self, *a: Hanging(orig(self, *a).value))
    r = FrankaRobot(ip="10.0.0.2")
    with pytest.raises(KeyboardInterrupt):
        with r:
            r.grasp(30.0)
    assert world.calls[-1] == "gripper_stop"
    assert not r._connected
