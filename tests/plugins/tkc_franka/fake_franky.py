"""A stand-in for the franky module at the hardware boundary: the adapter's franky calls land
here, and the failures are franky's own exception types (when franky is installed)."""
from __future__ import annotations

import types

import numpy as np

try:  # franky's real exception types, so the adapter is tested against what franky raises
    import franky as _real

    Exception_ = _real.Exception
    ControlException = _real.ControlException
    CommandException = _real.CommandException
    NetworkException = _real.NetworkException
    IncompatibleVersionException = _real.IncompatibleVersionException
    GripperException = _real.GripperException
except ImportError:  # pragma: no cover - same names and hierarchy without franky
    class Exception_(Exception):  # noqa: N801
        pass

    class ControlException(Exception_):
        pass

    class CommandException(Exception_):
        pass

    class NetworkException(Exception_):
        pass

    class IncompatibleVersionException(Exception_):
        pass

    class GripperException(Exception_):
        pass


class Future:
    def __init__(self, value: bool, finishes: bool = True) -> None:
        self.value, self.finishes = value, finishes

    def wait(self, timeout=None) -> bool:
        return self.finishes

    def get(self) -> bool:
        return self.value


class FakeArm:
    def __init__(self, world: "World") -> None:
        self.world = world
        self.relative_dynamics_factor = 1.0
        self.has_errors = False

    @property
    def current_cartesian_state(self):
        aff = types.SimpleNamespace(matrix=self.world.pose.copy())
        return types.SimpleNamespace(pose=types.SimpleNamespace(end_effector_pose=aff))

    def move(self, motion, asynchronous=False):
        self.world.calls.append("move")
        if self.world.fail_moves:
            self.world.fail_moves -= 1
            raise ControlException("libfranka: Move command aborted: motion aborted by reflex! [cartesian_reflex]")
        self.world.pose = self.world.pose @ motion.target.m

    def join_motion(self, timeout=None):
        return True

    def stop(self):
        self.world.calls.append("stop")

    def recover_from_errors(self):
        self.world.calls.append("recover")
        return self.world.recover_ok


class FakeGripper:
    def __init__(self, world: "World") -> None:
        self.world = world
        self.max_width = 0.08

    @property
    def width(self):
        return self.world.width

    def grasp_async(self, width, speed, force, epsilon_inner, epsilon_outer):
        self.world.calls.append(("grasp", round(width, 6), force, round(epsilon_inner, 6), round(epsilon_outer, 6)))
        self.world.width = self.world.object_width_m
        ok = width - epsilon_inner < self.world.width < width + epsilon_outer
        return Future(ok, finishes=not self.world.gripper_hangs)

    def open_async(self, speed):
        self.world.calls.append("open")
        self.world.width = self.max_width
        return Future(True)

    def move_async(self, width, speed):
        self.world.calls.append(("move_gripper", round(width, 6)))
        self.world.width = width
        return Future(True)

    def stop(self):
        self.world.calls.append("gripper_stop")
        return True


class World:
    """State of the fake robot and the failures to inject."""

    def __init__(self) -> None:
        self.pose = np.eye(4)
        self.pose[:3, 3] = [0.5, 0.0, 0.4]
        self.width = 0.04
        self.object_width_m = 0.03
        self.calls: list = []
        self.fail_moves = 0
        self.recover_ok = True
        self.gripper_hangs = False
        self.connect_error: BaseException | None = None


def module(world: World) -> types.SimpleNamespace:
    """A franky-shaped module bound to ``world``."""

    def robot(ip, realtime_config=None):
        if world.connect_error is not None:
            raise world.connect_error
        world.calls.append(("connect", ip, realtime_config))
        return FakeArm(world)

    def affine(m):
        return types.SimpleNamespace(m=np.asarray(m))

    return types.SimpleNamespace(
        Exception=Exception_, ControlException=ControlException, CommandException=CommandException,
        NetworkException=NetworkException, IncompatibleVersionException=IncompatibleVersionException,
        GripperException=GripperException,
        RealtimeConfig=types.SimpleNamespace(Enforce="enforce", Ignore="ignore"),
        ReferenceType=types.SimpleNamespace(Relative="relative", Absolute="absolute"),
        Robot=robot, Gripper=lambda ip: FakeGripper(world), Affine=affine,
        CartesianMotion=lambda target, ref: types.SimpleNamespace(target=target, ref=ref),
    )
