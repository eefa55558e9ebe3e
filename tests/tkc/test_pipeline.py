"""The pipeline on simulated images: known offsets in, matching dP out; bad input refused."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch
from fault_helpers import strict_json
from tkc_testing import compose

from tkc import registry
from tkc.errors import ConfigError, InputError
from tkc.testing import assert_says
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
    with pytest.raises(InputError) as e:
        pipe.estimate(demo.image[::2, ::2])
    assert_says(e, says=["current image is 120x160x3", "goal image is 240x320x3"])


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


# ---- finite or nothing: a stage returning NaN or inf is refused, naming the stage -----------------

class _BadSolver:
    name, min_points = "bad", 2

    def __init__(self, pose, rms=0.0):
        self.pose, self.rms = pose, rms

    def solve(self, g, c, s):
        from tkc.types import SolverResult
        return SolverResult(self.pose, self.rms, None)


class _BadCorrespondence:
    name = "bad_corr"

    def __init__(self, inner, value):
        self.inner, self.value = inner, value

    def match(self, goal, current, goal_uv):
        m = self.inner.match(goal, current, goal_uv)
        m.current_uv = np.asarray(m.current_uv, float).copy()
        m.current_uv[0, 1] = self.value
        return m


class _BadDescriptor:
    """``value`` everywhere (set after set_goal: the goal's descriptors were finite)."""
    name = "bad_desc"

    def __init__(self, inner, value):
        self.inner, self.value = inner, value

    def describe_one(self, image):
        import dataclasses
        d = self.inner.describe_one(image)
        return dataclasses.replace(d, desc=torch.full_like(d.desc, self.value))


def _bad(stage, value, pipe):
    from tkc.types import Pose2D
    if stage == "solver":
        return "solver", _BadSolver(Pose2D(value, 0.0, 0.0))
    if stage == "solver_rms":
        return "solver", _BadSolver(Pose2D(1.0, 0.0, 0.0), rms=value)
    if stage == "correspondence":
        return "correspondence", _BadCorrespondence(pipe.correspondence, value)
    return "descriptor", _BadDescriptor(pipe.descriptor, value)


@pytest.mark.parametrize("contact", [pytest.param("true", marks=pytest.mark.slow), "false"])
@pytest.mark.parametrize("stage,value,expected", [
    ("solver", math.nan, r"solver 'bad' returned a non-finite pose \(nan mm, \+0.000 mm, \+0.00 deg\) with rms 0.0 mm"),
    ("solver", math.inf, r"solver 'bad' returned a non-finite pose \(inf mm, "),
    ("solver", -math.inf, r"solver 'bad' returned a non-finite pose \(-inf mm, "),
    ("solver_rms", math.nan, r"solver 'bad' returned a non-finite pose \(\+1.000 mm, .* with rms nan mm"),
    ("correspondence", math.nan, r"correspondence 'bad_corr' returned a non-finite match for 1 of \d+ keypoints \(keypoint 0: "),
    ("correspondence", math.inf, r"correspondence 'bad_corr' returned a non-finite match .*, inf\) px"),
    ("descriptor", math.nan, r"descriptor 'bad_desc' returned non-finite descriptors \(NaN or inf\) for the current image"),
], ids=["solver-nan", "solver-inf", "solver-neg-inf", "solver-rms-nan", "corr-nan", "corr-inf", "desc-nan"])
def test_a_stage_returning_nan_or_inf_is_refused_naming_it(stage, value, expected, contact):
    from tkc.fsutil import json_text

    pipe, sensor, robot, _ = _setup(["task=gear", f"pipeline.contact={contact}"], (1.5, -1.0, 0.0))
    attr, bad = _bad(stage, value, pipe)
    setattr(pipe, attr, bad)
    robot.start_trial()
    est = pipe.estimate(sensor.capture())
    assert est.kind == "refused", est
    assert re.search(expected, est.reason), est.reason
    assert est.reason.endswith("the step is refused (a bug in the " + attr + " plugin)"), est.reason
    for p in (est.command, est.displacement, est.transform):
        assert (p.x_mm, p.z_mm, p.theta_deg) == (0.0, 0.0, 0.0)
    assert np.isfinite(est.matches.current_uv).all() and np.isfinite(est.matches.scores).all()
    strict_json(json_text(est.record()))  # standard JSON


def test_a_nan_solver_with_the_contact_stage_is_refused():
    """The quick tier's case with the contact stage on (the default)."""
    test_a_stage_returning_nan_or_inf_is_refused_naming_it("solver", math.nan, r"solver 'bad' returned a non-finite pose", "true")


def test_a_descriptor_with_non_finite_goal_descriptors_is_a_config_error():
    pipe, sensor, robot, demo = _setup(["task=gear"], (0, 0, 0))
    pipe.descriptor = _BadDescriptor(pipe.descriptor, math.nan)
    with pytest.raises(ConfigError) as e:
        pipe.set_goal(demo)
    assert_says(e, key="descriptor", value="'bad_desc'", says=["non-finite descriptors", "the goal image",
                                                               "a bug in the descriptor plugin", "pick another descriptor"])


@pytest.mark.parametrize("value, finite", [(math.nan, False), (math.inf, False), (-math.inf, False), (3e38, True)],
                         ids=["nan", "inf", "neg-inf", "overflowing-sum"])
def test_the_descriptor_check_finds_one_non_finite_cell_and_passes_a_sum_that_overflows(value, finite):
    """The fast path is a float32 sum: one NaN or inf cell makes it non-finite; finite cells whose sum
    overflows go to the elementwise check and pass."""
    from tkc.pipeline import NonFinite, _check_descriptors
    from tkc.types import DenseDescriptors

    desc = torch.full((8, 6, 5), 3e38 if finite else 0.5)
    desc[3, 2, 1] = value
    d = DenseDescriptors(desc, torch.arange(5.0), torch.arange(6.0), (6, 5))
    if finite:
        assert not torch.isfinite(desc.sum()) and _check_descriptors(d, "mine", "x", "") is None
    else:
        with pytest.raises(NonFinite) as e:
            _check_descriptors(d, "mine", "x", "")
        assert_says(e, key="descriptor", value="'mine'", says="non-finite descriptors")


def test_invalid_matches_may_hold_nan():
    """A correspondence may put NaN on a match it marks invalid: that match is left out, not refused."""
    pipe, sensor, robot, _ = _setup(["task=gear", "pipeline.contact=false"], (1.5, -1.0, 0.0))
    inner = pipe.correspondence

    class Marks:
        name = "marks"

        def match(self, goal, current, goal_uv):
            m = inner.match(goal, current, goal_uv)
            m.current_uv = np.asarray(m.current_uv, float).copy()
            m.current_uv[-1] = np.nan
            m.valid = np.r_[m.valid_mask[:-1], False]
            return m

    pipe.correspondence = Marks()
    robot.start_trial()
    est = pipe.estimate(sensor.capture())
    assert est.kind != "refused" and not est.used[-1], est.reason
