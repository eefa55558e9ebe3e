"""The pipeline on simulated images: known offsets in, matching dP out; bad input refused."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_testing import compose

from tkc import registry
from tkc.errors import ConfigError, InputError
from tkc.app import build_rig, obtain_demo, sensor_calibration
from tkc.pipeline import build_pipeline


def _setup(overrides, fixed):
    cfg = compose(overrides + [f"robot.fixed_offset={{x_mm: {fixed[0]}, z_mm: {fixed[1]}, theta_deg: {fixed[2]}}}"])
    calib = sensor_calibration(cfg["sensor"])
    ctx = registry.BuildContext(task=cfg["task"], seed=0, calibration=calib)
    pipe = build_pipeline(cfg, ctx)
    sensor, robot = build_rig(cfg, ctx)
    demo = obtain_demo(cfg["task"], sensor, robot, calib)
    pipe.set_goal(demo)
    return pipe, sensor, robot, demo


@pytest.mark.parametrize("offset", [(1.5, -1.0, 0.0), (-2.0, 1.5, 2.0), (0.8, 2.0, -1.5)])
def test_estimate_recovers_true_offset_gear(offset):
    pipe, sensor, robot, _ = _setup(["task=gear"], offset)
    robot.start_trial()
    est = pipe.estimate(sensor.capture())
    truth = robot.true_offset()
    err = np.hypot(est.displacement.x_mm - truth.x_mm, est.displacement.z_mm - truth.z_mm)
    assert err < 0.4, (est.displacement, truth)
    assert abs(est.displacement.theta_deg - truth.theta_deg) < 3.0  # single shot; the loop refines it
    # the command undoes the offset: offset * command ~ identity
    back = truth.compose(est.command)
    assert back.norm_mm < 0.4


def test_image_of_other_size_is_refused():
    pipe, sensor, robot, demo = _setup(["task=gear"], (0, 0, 0))
    with pytest.raises(InputError, match="current image is 120x160x3 but the demonstration's goal image is 240x320x3"):
        pipe.estimate(demo.image[::2, ::2])


def test_two_point_with_three_keypoints_is_refused():
    with pytest.raises(ConfigError, match="two_point needs exactly 2 keypoints"):
        _setup(["task=gear", "solver=two_point", "task.keypoints_uv=[[79,61],[240,61],[160,100]]"], (0, 0, 0))


def test_rigid_with_one_keypoint_is_refused():
    with pytest.raises(ConfigError, match="needs at least 2 keypoints"):
        _setup(["task=gear", "task.keypoints_uv=[[79,61]]"], (0, 0, 0))


def test_goal_described_once():
    pipe, sensor, robot, _ = _setup(["task=gear"], (1, 1, 0))
    calls = []
    orig = pipe.descriptor.describe
    pipe.descriptor.describe = lambda ims: calls.append(len(ims)) or orig(ims)
    robot.start_trial()
    for _ in range(3):
        pipe.estimate(sensor.capture())
    assert calls == [1, 1, 1]  # only the current images; the goal was described in set_goal


def test_background_subtraction_removes_the_sensor_pattern():
    pipe, sensor, robot, demo = _setup(["task=gear", "pipeline.subtract_background=true"], (0, 0, 0))
    assert demo.background is not None
    flat = pipe.preprocess(demo.background)
    assert np.abs(flat.astype(int) - 128).max() == 0  # the background itself becomes uniform grey
    contact = pipe.preprocess(demo.image)
    assert contact.std() > 3 * flat.std() + 1


def test_two_point_on_a_task_with_extra_keypoints_uses_only_the_demonstrated_two():
    pipe, sensor, robot, demo = _setup(["task=gear", "solver=two_point"], (1.0, -1.0, 0.0))
    assert pipe.settings.extra_keypoints > 0 and len(pipe.keypoints_uv) == 2
    robot.start_trial()
    est = pipe.estimate(sensor.capture())
    assert len(est.matches.goal_uv) == 2
