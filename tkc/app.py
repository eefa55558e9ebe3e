"""Run assembly: from Hydra overrides to a composed config, and from a config to what a command
works with -- the sensor calibration, the plugins' :class:`~tkc.registry.BuildContext`, the rig
(sensor and robot) and the demonstration.

One place for what ``tkc run`` (:mod:`tkc.loop`), ``tkc eval``, ``tkc dataset``, ``tkc match``
and the hardware commands (``tkc demo``, ``tkc calibrate``, ``tkc record``) all do before their
own work::

    settings = settings_of(compose("config", ["task=gear", "seed=3"]))  # checked once: typed objects
    context = build_context(settings, run_dir)            # task, seed, run folder, calibration
    sensor, robot = build_rig(settings, context)          # not yet connected
    with sensor, robot:
        demo = obtain_demo(settings.task, sensor, robot, context.calibration)

Each helper takes the :class:`~tkc.settings.Settings`; a plain config (a mapping or DictConfig)
is also accepted and checked on entry (:func:`settings_of`).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping, Sequence

from tkc import registry
from tkc.config import register_plugin_configs
from tkc.demo import Demonstration, check_keypoints
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.interfaces import Demonstrable, Robot, Sensor
from tkc.jobguard import bad_group_override, hydra_sentence
from tkc.profiles import check_same_sensor, sensor_geometry
from tkc.settings import Settings, TaskConfig, settings_of, validate, validate_node  # Settings, settings_of, validate: re-exported


def compose(config_name: str = "config", overrides: Sequence[str] = (), config_dir: str | Path | None = None
            ) -> dict[str, Any]:
    """A resolved tkc config (``config`` or ``eval``) with Hydra ``overrides``, outside a Hydra app.

    Args:
        config_dir: an extra folder of config groups searched first (like ``--config-dir``),
            e.g. one holding ``sensor/my_mini.yaml`` written by ``tkc calibrate``.
    Raises:
        ConfigError: one sentence for a malformed override, an unknown option or a bad config
            file (the typed schema is not checked here: :func:`tkc.settings.validate`).
    """
    from hydra import compose as _compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    overrides = list(overrides)
    user = [o for o in overrides if not o.startswith("++task.pipeline.extra_keypoints")]  # only what was typed
    if config_dir:
        d = Path(config_dir).expanduser().resolve()
        if not d.is_dir():
            raise ConfigError(f"--config-dir {str(d)!r} is not a folder")
        overrides.append(f"hydra.searchpath=[file://{d}]")
    register_plugin_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module("tkc.conf", version_base="1.3"):
            cfg = _compose(config_name, overrides=overrides)
        return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    except (HydraException, OmegaConfBaseException, ValueError, TypeError) as e:
        raise ConfigError(bad_group_override(user, config_name) or hydra_sentence(e)) from None
    finally:
        GlobalHydra.instance().clear()


def sensor_calibration(sensor_cfg: Mapping[str, Any]) -> SensorCalibration:
    """The :class:`SensorCalibration` of ``cfg.sensor`` (its ``calibration`` node over its ``profile``'s
    geometry, :mod:`tkc.profiles`; the default when absent), checked by the schema of the one pass."""
    return sensor_geometry(sensor_cfg)


def build_context(cfg: Settings | Mapping[str, Any], run_dir: str | Path = ".",
                  calibration: SensorCalibration | None = None) -> registry.BuildContext:
    """The plugins' :class:`~tkc.registry.BuildContext` for a run in ``run_dir``: the task (as a
    mapping of all :class:`~tkc.settings.TaskConfig` keys), the seed and the calibration
    (``calibration``, else the configured sensor's)."""
    s = settings_of(cfg)
    calib = calibration if calibration is not None else (
        s.calibration if s.calibration is not None else SensorCalibration.from_config(None))
    return registry.BuildContext(task=dataclasses.asdict(s.task), seed=s.seed, run_dir=Path(run_dir),
                                 calibration=calib)


def build_rig(cfg: Settings | Mapping[str, Any], context: registry.BuildContext) -> tuple[Sensor, Robot]:
    """The selected sensor and robot (the sensor's ``calibration`` is not an option), built but not
    yet connected (enter them as context managers)."""
    s = settings_of(cfg)
    sensor = registry.build("sensor", s.plugin("sensor"), context)
    robot = registry.build("robot", s.plugin("robot"), context)
    return sensor, robot


def obtain_demo(task: TaskConfig | Mapping[str, Any], sensor: Sensor, robot: Robot, calib: SensorCalibration
                ) -> Demonstration:
    """Load ``task.demo`` (its own keypoints, or ``task.demo_keypoints_uv`` if given), or record one in a
    simulator that can go to the demonstrated grasp (keypoints from ``task.keypoints_uv``); the
    sensor and robot are connected. A plain ``task`` mapping is checked against :class:`TaskConfig`."""
    if not isinstance(task, TaskConfig):
        task = validate_node(TaskConfig, task, "task")
    if task.demo:
        demo = Demonstration.load(task.demo)

        check_same_sensor(demo.calibration, calib, f"the demonstration {task.demo!r}")
        if task.demo_keypoints_uv:  # replace the recorded keypoints: +task.demo_keypoints_uv=[[u,v],...]
            demo.keypoints_uv = check_keypoints(list(task.demo_keypoints_uv), demo.image_size,
                                                "task.demo_keypoints_uv")
        return demo
    if not isinstance(robot, Demonstrable):
        raise ConfigError(
            f"task.demo is not set and robot {robot.name!r} cannot demonstrate by itself; record a demonstration "
            f"with 'tkc demo' and pass task.demo=PATH"
        )
    if not task.keypoints_uv:
        raise ConfigError(f"task {task.name!r} has no keypoints_uv for its simulated demonstration; set task.keypoints_uv")
    robot.release()
    background = sensor.capture()  # nothing in contact: the background frame
    robot.go_to_demonstration()
    image = sensor.capture()
    kp = check_keypoints(list(task.keypoints_uv), image.shape[:2], "task.keypoints_uv")
    width = robot.gripper_width_mm() or 0.0
    return Demonstration(image=image, keypoints_uv=kp, gripper_width_mm=width, calibration=calib,
                         task=task.name, source=type(robot).__name__, background=background)
