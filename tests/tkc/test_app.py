"""Run assembly (tkc.app): compose, calibration, context, rig and demonstration, as every command
(run, eval, dataset, match, demo, calibrate, record) gets them."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tkc import app
from tkc.demo import Demonstration
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.interfaces import Demonstrable, GroundTruth, Robot, Sensor
from tkc.testing import assert_says


@pytest.fixture(scope="module")
def gear():
    return app.compose("config", ["task=gear", "seed=3"])


def test_compose_resolves_overrides_and_names_a_bad_one_in_a_sentence(gear):
    assert gear["task"]["name"] == "gear" and gear["seed"] == 3 and gear["robot"]["name"] == "sim"
    with pytest.raises(ConfigError) as e:
        app.compose("config", ["task=no_such_task"])
    assert_says(e, key="task", value="no_such_task")
    with pytest.raises(ConfigError) as e:
        app.compose("config", [], config_dir="/no/such/tkc/config/dir")
    assert_says(e, key="--config-dir", value="/no/such/tkc/config/dir", says="is not a folder")


def test_compose_searches_a_config_dir_first(tmp_path):
    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "mine.yaml").write_text("defaults:\n  - gear\n  - _self_\nname: mine\n")
    assert app.compose("config", ["task=mine"], config_dir=tmp_path)["task"]["name"] == "mine"


def test_calibration_and_context_from_the_config(gear, tmp_path):
    calib = app.sensor_calibration(gear["sensor"])
    assert isinstance(calib, SensorCalibration)
    assert calib.as_dict() == SensorCalibration.from_config(gear["sensor"]["calibration"]).as_dict()
    ctx = app.build_context(gear, tmp_path)
    assert ctx.seed == 3 and ctx.run_dir == Path(tmp_path) and ctx.task["name"] == "gear"
    assert ctx.calibration.as_dict() == calib.as_dict()
    own = SensorCalibration()
    assert app.build_context(gear, tmp_path, calibration=own).calibration is own
    with pytest.raises(ConfigError) as e:
        app.sensor_calibration({"calibration": 3})
    assert_says(e, key="sensor.calibration", value=3, allowed="a mapping {mm_per_px, center_px, axes, image_size}")
    with pytest.raises(ConfigError) as e:
        app.build_context({**gear, "seed": -1}, tmp_path)
    assert_says(e, key="seed", value=-1, allowed="in [0, 4294967296)")
    with pytest.raises(ConfigError) as e:
        app.build_context({**gear, "seed": "x"}, tmp_path)
    assert_says(e, key="seed", value="'x'", allowed="an integer in [0, 4294967296)")


def test_build_rig_gives_the_simulated_sensor_and_robot_not_yet_connected(gear, tmp_path):
    ctx = app.build_context(gear, tmp_path)
    sensor, robot = app.build_rig(gear, ctx)
    assert isinstance(sensor, Sensor) and isinstance(robot, Robot)
    assert isinstance(robot, Demonstrable) and isinstance(robot, GroundTruth)
    assert not sensor.is_hardware and not robot.is_hardware
    assert not sensor.is_connected and not robot.is_connected
    with sensor, robot:
        assert sensor.is_connected and robot.is_connected
        assert sensor.capture().ndim == 3
    assert not sensor.is_connected and not robot.is_connected


def test_obtain_demo_records_one_in_the_simulator_or_loads_task_demo(gear, tmp_path):
    ctx = app.build_context(gear, tmp_path)
    sensor, robot = app.build_rig(gear, ctx)
    with sensor, robot:
        demo = app.obtain_demo(gear["task"], sensor, robot, ctx.calibration)
    assert demo.task == "gear" and demo.background is not None
    assert np.allclose(demo.keypoints_uv, gear["task"]["keypoints_uv"])
    demo.save(tmp_path / "demo")
    task = {**gear["task"], "demo": str(tmp_path / "demo"), "demo_keypoints_uv": [[100, 80], [200, 90]]}
    loaded = app.obtain_demo(task, sensor, robot, ctx.calibration)  # nothing captured: the rig is not connected
    assert np.array_equal(loaded.image, demo.image) and loaded.keypoints_uv.tolist() == [[100, 80], [200, 90]]


class _Arm(Robot):
    """A robot that cannot demonstrate by itself (no go_to_demonstration)."""

    name = "arm"

    def grasp(self, width_mm: float) -> None: ...

    def release(self) -> None: ...

    def move_relative(self, command) -> None: ...

    def gripper_width_mm(self) -> float | None:
        return None


def test_a_robot_that_cannot_demonstrate_needs_task_demo(gear):
    with pytest.raises(ConfigError) as e:
        app.obtain_demo({"name": "gear"}, None, _Arm(), SensorCalibration())
    assert_says(e, key="task.demo", value="'arm'", says=["is not set", "cannot demonstrate", "'tkc demo'",
                                                         "task.demo=PATH"])
    with pytest.raises(ConfigError) as e:
        app.obtain_demo({"name": "t"}, None, _Sim(), SensorCalibration())
    assert_says(e, value="t", says="has no keypoints_uv")


class _Sim(_Arm):
    def go_to_demonstration(self) -> None: ...

    def start_trial(self) -> None: ...


def test_every_command_assembles_through_tkc_app():
    """run, eval, dataset, match and the hardware commands share one assembly (no second copy)."""
    import tkc.eval.commands
    import tkc.eval.generate
    import tkc.loop
    from tkc_hwtools import calibrate_cmd, demo_cmd, record_cmd

    for mod in (tkc.loop, tkc.eval.generate, calibrate_cmd, demo_cmd, record_cmd):
        assert not hasattr(mod, "sensor_calibration") or mod.sensor_calibration is app.sensor_calibration
        assert not hasattr(mod, "build_rig") or mod.build_rig is app.build_rig
    assert tkc.eval.commands.compose is app.compose
    assert Demonstration  # the type obtain_demo returns


def test_the_helpers_take_the_checked_settings_and_a_plain_config_is_checked_once(gear, tmp_path, monkeypatch):
    from tkc import settings

    s = app.settings_of(gear)
    assert isinstance(s, settings.Settings) and app.settings_of(s) is s
    calls = []
    real = settings.validate
    monkeypatch.setattr(settings, "validate", lambda c: calls.append(c) or real(c))
    ctx = app.build_context(s, tmp_path)
    sensor, robot = app.build_rig(s, ctx)
    assert calls == []  # Settings are used as they are: nothing is checked twice
    assert ctx.seed == 3 and ctx.task["name"] == "gear" and ctx.task == dataclasses.asdict(s.task)
    assert ctx.calibration == s.calibration and isinstance(sensor, Sensor) and isinstance(robot, Robot)
    with sensor, robot:
        demo = app.obtain_demo(s.task, sensor, robot, ctx.calibration)
    assert demo.task == "gear" and np.allclose(demo.keypoints_uv, gear["task"]["keypoints_uv"])
    app.build_context(gear, tmp_path)
    assert len(calls) == 1  # a plain config: checked once, on entry


def test_build_pipeline_of_settings_is_the_pipeline_of_the_config(tmp_path):
    from tkc.pipeline import build_pipeline

    cfg = app.compose("config", ["task=block", "descriptor.stride=8", "++task.pipeline.min_ncc=0.3"])
    s = app.settings_of(cfg)
    a, b = build_pipeline(s), build_pipeline(cfg)
    for p in (a, b):
        assert (p.descriptor.name, p.correspondence.name, p.solver.name) == ("contact", "argmax", "ransac")
        assert p.descriptor.stride == 8
    assert a.settings == b.settings == s.pipeline and a.settings.min_ncc == 0.3  # the task's hint applied
    assert a.confidence == b.confidence == s.confidence
    assert vars(a.descriptor).keys() == vars(b.descriptor).keys()
    with pytest.raises(ConfigError) as e:
        build_pipeline({**cfg, "descriptor": {**cfg["descriptor"], "stride": 1000}})
    assert_says(e, key="descriptor.stride", value=1000, allowed="in [1, 64]")
