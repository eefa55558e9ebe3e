"""tkc.registration: the values the registration stages exchange."""
from __future__ import annotations

import numpy as np

from tkc import alignment as al
from tkc.geometry import SensorCalibration
from tkc.pipeline import PipelineSettings
from tkc.registration import Hypothesis, Pyramid, RegistrationContext, distinct
from tkc.types import Pose2D


def test_pyramid_shrinks_each_scale_once_and_keeps_the_full_field():
    f = np.random.default_rng(0).standard_normal((240, 320, 3)).astype(np.float32)
    p = Pyramid(f)
    assert p.full is f and p[1] is f and p.channels == 3
    assert p[4].shape == (60, 80, 3) and np.allclose(p[4], al.shrink(f, 4))
    assert p[4] is p[4]  # computed once
    assert Pyramid(f[..., 0]).channels == 1


def test_context_of_a_pipeline_node_takes_its_keys_and_the_calibration():
    calib = SensorCalibration(mm_per_px=(0.05, 0.05))
    s = PipelineSettings(max_shift_mm=4.0, min_ncc=0.55, repeats=False)
    ctx = RegistrationContext.of(calib, s)
    assert (ctx.max_shift_mm, ctx.min_ncc, ctx.repeats, ctx.calibration) == (4.0, 0.55, False, calib)
    assert ctx.max_shift_px == 80.0 and ctx.min_separation_px == 20.0
    assert RegistrationContext.of(calib, object()).min_ncc == RegistrationContext().min_ncc  # missing keys: defaults


def test_two_hypotheses_are_distinct_a_separation_or_three_angle_steps_apart():
    ctx = RegistrationContext()
    h = lambda x, th=0.0: Hypothesis(np.eye(2, 3), Pose2D(x, 0.0, th))  # noqa: E731
    assert not distinct(h(0.0), h(0.9), ctx) and distinct(h(0.0), h(1.0), ctx)
    assert not distinct(h(0.0), h(0.0, 5.9), ctx) and distinct(h(0.0), h(0.0, 6.0), ctx)
