"""tkc_sim.sensor: the simulated GelSight Mini's frames, the gel calibration it offers, its thread
setting and its one-sentence errors (the capture state per grasp: test_world.py)."""
from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from tkc_sim.presses import sim_calibration

from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext, build
from tkc.shape import SHARED_CALIBRATION
from tkc.testing import assert_says

BLOCK = {"kind": "block", "width_mm": 18.0, "height_mm": 30.0, "top_mm": 3.5}


def _context(obj=BLOCK):
    return BuildContext(task={"name": "t", "object": dict(obj) if obj else None}, seed=0, calibration=SensorCalibration())


@pytest.fixture(scope="module")
def built():
    ctx = _context()
    sensor, robot = build("sensor", {"name": "sim"}, ctx), build("robot", {"name": "sim"}, ctx)
    robot.start_trial()
    return sensor, robot, ctx


def test_frames_are_rgb_uint8_of_the_calibrations_size_and_differ_by_noise_only(built):
    sensor, _, _ = built
    a, b = sensor.capture(), sensor.capture()
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    d = np.abs(a.astype(int) - b.astype(int))
    assert 0 < d.mean() < 3  # the per-frame noise (noise_std 0.9 levels), the same contact


def test_the_sensor_and_robot_share_one_world(built):
    sensor, robot, _ = built
    assert sensor.world is robot.world and robot.observed_by(sensor)


def test_it_offers_the_gel_calibration_of_its_own_optics(built):
    sensor, _, ctx = built
    factory = ctx.shared[SHARED_CALIBRATION]
    assert isinstance(factory, functools.partial) and factory.func is sim_calibration
    optics = factory.args[0]
    assert optics["image_size"] == (240, 320) and optics["mm_per_px"] == (sensor.renderer.su, sensor.renderer.sv)
    assert (optics["background"], optics["noise_std"], optics["calibration_file"]) == ("taxim_mini", 0.9, None)


def test_capture_restores_torchs_thread_count(built):
    sensor, _, _ = built
    saved = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        sensor.capture()
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(saved)


@pytest.mark.parametrize("opts, words", [({"noise_std": -1.0}, "noise_std"), ({"mjpg_quality": 101}, "mjpg_quality"),
                                         ({"supersample": 0}, "supersample")])
def test_bad_options_are_one_sentence(opts, words):
    with pytest.raises(ConfigError, match=words):
        build("sensor", {"name": "sim", **opts}, _context())


def test_a_task_without_a_simulator_object_says_what_to_give():
    with pytest.raises(ConfigError) as e:
        build("sensor", {"name": "sim"}, _context(obj=None))
    assert_says(e, key="task.object", value="'t'", says=["has no simulator object", "is null"])
