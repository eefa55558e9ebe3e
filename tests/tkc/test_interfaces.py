"""The device base and the capability Protocols of tkc/interfaces.py, and the parallel-launcher
refusal that covers any hardware device (sensor or robot)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from tkc.errors import ConfigError
from tkc.interfaces import Demonstrable, Device, GroundTruth, KinematicOffset, Robot, Sensor, hardware_devices
from tkc.testing import assert_says


class Cam(Sensor):
    def capture(self):
        return np.zeros((4, 4, 3), np.uint8)


def test_device_base_lifecycle_and_context_manager():
    c = Cam()
    assert isinstance(c, Device) and not c.is_connected and not c.is_hardware
    with c as same:
        assert same is c and c.is_connected
    assert not c.is_connected
    with pytest.raises(RuntimeError):
        with c:
            raise RuntimeError("boom")
    assert not c.is_connected  # disconnected on the way out of an exception


def test_builtin_capabilities_are_runtime_checkable_protocols():
    from tkc_franka.robot import FrankaRobot
    from tkc_sim.robot import SimRobot

    assert issubclass(SimRobot, Demonstrable) and issubclass(SimRobot, GroundTruth)
    assert not issubclass(SimRobot, KinematicOffset)
    assert issubclass(FrankaRobot, KinematicOffset) and not issubclass(FrankaRobot, Demonstrable)
    assert issubclass(FrankaRobot, Robot) and FrankaRobot.is_hardware


def test_hardware_devices():
    from tkc_gelsight.sensor import GelSightMini

    g = GelSightMini(device="/dev/null-never-opened")
    assert hardware_devices(Cam(), g) == [g] and not g.is_connected


def test_a_hardware_sensor_is_refused_under_a_parallel_launcher(tmp_path):
    """The real gelsight_mini plugin with the simulated robot: refused before anything connects."""
    from tkc import loop
    from tkc_testing import compose

    cfg = compose(["task=gear", "sensor=gelsight_mini", "sensor.device=/dev/tkc-no-such-camera"])
    cfg["sensor"]["calibration"] = compose(["task=gear"])["sensor"]["calibration"]
    with pytest.raises(ConfigError) as e:
        loop.run(cfg, tmp_path / "run", extra={"parallel_launcher": "hydra_plugins.x.JoblibLauncher"})
    assert_says(e, key="sensor", value="'gelsight_mini'", says=["is real hardware", "parallel launcher"])
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "error" and s["error_type"] == "ConfigError"
    # the same config with the basic launcher gets as far as opening the (missing) camera
    with pytest.raises(Exception) as e:
        loop.run(cfg, tmp_path / "run2", extra={})
    assert "parallel launcher" not in str(e.value)
