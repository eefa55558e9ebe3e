"""Ctrl-C while the Franka moves or grasps: the arm (or gripper) is stopped before the run ends.
At the franky boundary (fake_franky); tests/tkc/test_faults.py covers the closed loop and
test_franky_sim.py a real SIGINT during a move against franky-sim."""
import signal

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


def _franky_join(finish: bool):
    """join_motion as franky's: it runs Python's signal handlers while it waits and, when one
    raises, preempts the motion (``finish=False``: its own exception in place of the
    KeyboardInterrupt) or, at the motion's end, returns as if nothing happened (``finish=True``)."""
    def join(self, timeout=None):
        try:
            signal.raise_signal(signal.SIGINT)  # the user presses Ctrl-C; the handler runs here
        except KeyboardInterrupt:
            if not finish:
                raise fake_franky.ControlException("libfranka: Move command preempted!") from None
        return True
    return join


@pytest.mark.parametrize("finish", [False, True], ids=["preempted", "swallowed"])
def test_ctrl_c_that_franky_turns_into_its_own_exception_is_a_ctrl_c(world, monkeypatch, finish):
    monkeypatch.setattr(fake_franky.FakeArm, "join_motion", _franky_join(finish))
    before = signal.getsignal(signal.SIGINT)
    r = FrankaRobot(ip="10.0.0.2")
    with pytest.raises(KeyboardInterrupt):  # not HardwareError: the run ends as interrupted (exit 130)
        with r:
            r.move_relative(Pose2D(1.0, 0.0, 0.0))
    assert world.calls[-3:] == ["move", "stop", "recover"]
    assert not r._connected
    assert signal.getsignal(signal.SIGINT) is before  # the previous handler is back


def test_a_sigint_handler_that_does_not_raise_lets_the_move_finish(world, monkeypatch):
    monkeypatch.setattr(fake_franky.FakeArm, "join_motion", _franky_join(False))
    seen = []
    previous = signal.signal(signal.SIGINT, lambda *a: seen.append(a[0]))  # e.g. an application's "stop later"
    try:
        r = FrankaRobot(ip="10.0.0.2")
        with r:
            r.move_relative(Pose2D(1.0, 0.0, 0.0))
        assert seen == [signal.SIGINT] and world.calls[-1] == "move"
    finally:
        signal.signal(signal.SIGINT, previous)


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
