"""descriptor=shape: the reconstructed gel slopes (tkc.shape) as the registration field.

It keeps the descriptor and field contracts, is calibrated from simulated ball presses in the
simulator (once per process), says what to run on a real sensor without a calibration, and on the
simulator's smooth relief verifies poses that the contact field refuses."""
from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
import pytest
from tkc_testing import compose

from tkc import registry, testing
from tkc.app import build_context, build_rig, obtain_demo
from tkc.contact import ContactEstimator
from tkc.errors import ConfigError
from tkc.types import Pose2D


@contextmanager
def _rig(task: str, seed: int = 0, overrides: tuple[str, ...] = ()):
    cfg = compose([f"task={task}", f"seed={seed}", *overrides])
    ctx = build_context(cfg)
    sensor, robot = build_rig(cfg, ctx)
    with sensor, robot:
        yield cfg, ctx, obtain_demo(cfg["task"], sensor, robot, ctx.calibration), sensor, robot


def _shot(sensor, robot, offset: Pose2D, depth_mm: float):
    """An image at an exact gripper offset and press depth, and the object's true motion goal -> current."""
    robot.release()
    robot.world.offset = offset
    robot.grasp(0.0)
    robot.world.press_depth_mm = depth_mm
    return sensor.capture(), robot.true_offset().inverse()


@pytest.fixture(scope="module")
def sim_context():
    """A simulator run's build context (its sensor offers the simulated gel's calibration)."""
    with _rig("relief") as (_, ctx, demo, _s, _r):
        yield ctx, demo


def test_the_shape_descriptor_keeps_the_descriptor_and_field_contracts(sim_context):
    ctx, _ = sim_context
    d = registry.build("descriptor", {"name": "shape"}, ctx)
    testing.check_descriptor(d)
    testing.check_field(d)  # also without a no-contact frame (the image's own blur stands for it)


def test_the_shape_field_is_finite_near_zero_on_untouched_gel_and_strong_on_the_contact(sim_context):
    ctx, demo = sim_context
    d = registry.build("descriptor", {"name": "shape"}, ctx)
    touched = d.field(demo.image, demo.background)
    untouched = d.field(demo.background, demo.background)
    assert touched.shape == (*demo.image.shape[:2], 3) and touched.dtype == np.float32
    assert np.isfinite(touched).all()
    # the background against itself: (almost) no slope (the model's constant term, band-passed away)
    assert np.sqrt((untouched ** 2).mean()) < 1e-2 * np.sqrt((touched ** 2).mean())
    # locally zero-mean (band-passed): the mean over the frame is small against its spread
    assert np.abs(touched.mean((0, 1))).max() < 0.1 * touched.std()


def test_in_the_simulator_the_gel_is_calibrated_once_per_process_from_ball_presses(sim_context):
    ctx, _ = sim_context
    a = registry.build("descriptor", {"name": "shape"}, ctx)
    b = registry.build("descriptor", {"name": "shape"}, ctx)
    ca, cb = a.calibration(), b.calibration()
    assert ca is cb
    assert sorted(set(ca.ball_mm)) == [4.0, 5.0, 6.0, 8.0]
    assert tuple(ca.image_size) == (240, 320)


def test_a_calibration_file_is_used_and_a_real_sensor_without_one_is_told_what_to_run(sim_context, tmp_path):
    ctx, demo = sim_context
    calib = registry.build("descriptor", {"name": "shape"}, ctx).calibration()
    path = calib.save(tmp_path / "gel.json")
    from_file = registry.build("descriptor", {"name": "shape", "calibration": str(path)})
    np.testing.assert_allclose(from_file.field(demo.image, demo.background),
                               registry.build("descriptor", {"name": "shape"}, ctx).field(demo.image, demo.background),
                               atol=1e-4)
    bare = registry.build("descriptor", {"name": "shape"}, registry.BuildContext())  # no simulator in the run
    with pytest.raises(ConfigError) as e:
        bare.field(demo.image, demo.background)
    testing.assert_says(e, says=["tkc shape calibrate", "descriptor.calibration=gel.json"])


@pytest.mark.slow
def test_on_the_smooth_relief_the_shape_field_verifies_a_known_offset_that_the_contact_field_refuses():
    with _rig("relief") as (_, ctx, demo, sensor, robot):
        # pressed deeper than the demonstration (0.5 mm), 3.6 and 4.6 mm off
        shots = [_shot(sensor, robot, Pose2D(-3.0, 2.0, -2.0), 0.7), _shot(sensor, robot, Pose2D(1.0, 4.5, -7.0), 0.65)]
    shape = registry.build("descriptor", {"name": "shape"}, ctx)
    by_shape = ContactEstimator(demo.calibration, field=shape.field)
    by_shape.set_goal(demo.image, demo.background)
    by_contact = ContactEstimator(demo.calibration)
    by_contact.set_goal(demo.image, demo.background)
    for image, want in shots:
        r = by_shape.estimate(image, background=demo.background)
        assert r.verified and not r.ambiguous, r.reason
        assert math.hypot(r.best.pose.x_mm - want.x_mm, r.best.pose.z_mm - want.z_mm) < 0.3
        assert abs(r.best.pose.theta_deg - want.theta_deg) < 2.0
        c = by_contact.estimate(image, background=demo.background)
        assert not c.verified, c.best


@pytest.mark.slow
def test_swapping_the_contact_descriptor_for_shape_changes_the_estimate(tmp_path):
    from tkc import loop

    dps = {}
    for desc in ("contact", "shape"):
        smooth = ["descriptor.smooth=contact"] if desc == "contact" else []  # the contact field, not the switch
        cfg = compose(["task=relief", "seed=1", f"descriptor={desc}", *smooth, "loop.max_iters=1",
                       "robot.fixed_offset={x_mm: 1.5, z_mm: -1.0, theta_deg: 2.0}"])
        s = loop.run(cfg, tmp_path / desc, echo=lambda *_: None)
        dps[desc] = (s["last_estimate"], s.get("field"))
    assert dps["contact"][0] != dps["shape"][0]
    assert dps["shape"][1]["field"] == "shape" and dps["shape"][1]["channels"] == 3


def test_the_conformance_check_without_a_sensor_skips_it_naming_the_calibration_to_make():
    r = testing.check("descriptor", "shape")  # `tkc plugins --check`: no sensor built, no calibration file
    assert r.status == "skipped" and "tkc shape calibrate" in r.message, str(r)


# ---- the default descriptor (contact) registers a smooth goal's shape --------------------------------

def _textured(demo) -> np.ndarray:
    """The relief's goal with a strong texture pressed into it: 40-level squares, 8 px apart."""
    v, u = np.mgrid[0:demo.image.shape[0], 0:demo.image.shape[1]]
    squares = (((u // 8) + (v // 8)) % 2 * 40).astype(np.int16)[..., None]
    return np.clip(demo.image.astype(np.int16) + squares, 0, 255).astype(np.uint8)


def test_the_contact_descriptor_registers_the_shape_field_of_a_smooth_goal(sim_context):
    from tkc.field import field_of
    from tkc_classic.contact import SMOOTH_BELOW, texture

    ctx, demo = sim_context
    contact = registry.build("descriptor", {"name": "contact", "smooth": "shape"}, ctx)
    assert texture(demo.image, demo.background) < SMOOTH_BELOW  # the relief: 3.4 colour levels
    fn, info = field_of(contact, None, demo.image, demo.background)  # what the pipeline asks, once per demonstration
    assert info["field"] == "shape (smooth goal)" and info["texture"] < SMOOTH_BELOW
    shape = registry.build("descriptor", {"name": "shape"}, ctx)
    np.testing.assert_allclose(fn(demo.image, demo.background), shape.field(demo.image, demo.background), atol=1e-5)

    textured = _textured(demo)
    assert texture(textured, demo.background) > SMOOTH_BELOW
    fn, info = contact.field_for(textured, demo.background)
    assert info["field"] == "contact"
    np.testing.assert_array_equal(fn(textured, demo.background), contact.field(textured, demo.background))


def test_the_smooth_rule_is_opt_in_and_without_a_gel_calibration_the_record_says_why(sim_context):
    ctx, demo = sim_context
    default = registry.build("descriptor", {"name": "contact"}, ctx)  # smooth=contact: 2 false convergences in 40 relief seeds
    fn, info = default.field_for(demo.image, demo.background)
    assert info["field"] == "contact" and fn(demo.image, demo.background).shape[-1] == 1
    bare = registry.build("descriptor", {"name": "contact", "smooth": "shape"}, registry.BuildContext())  # no calibration
    fn, info = bare.field_for(demo.image, demo.background)
    assert info["field"] == "contact" and "sensor.calibration_file" in info["smooth"]
    assert fn(demo.image, demo.background).shape[-1] == 1
    shape = registry.build("descriptor", {"name": "shape"}, ctx)  # descriptor=shape: its field whatever the texture
    assert shape.field_for(_textured(demo), demo.background)[1]["field"] == "shape"
