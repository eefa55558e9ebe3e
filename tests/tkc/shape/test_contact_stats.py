"""tkc.shape.contact_stats: press depth, contact area and tilt of a frame, and the check that a
re-grasp reproduced the demonstrated grasp (simulated ball presses with exact truth)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from shape_testing import MM_PER_PX, calibration, presses, renderer, run_calibration

from tkc.errors import InputError
from tkc.registry import BuildContext
from tkc.shape import SHARED_CALIBRATION, Calibration
from tkc.shape.contact_stats import (ContactMonitor, ContactStats, calibration_id, calibration_info, drift_corrected,
                                     fit_tilt, for_run, stats_of)

MIRROR = ((1.0, 0.0), (0.0, -1.0))  # image right = +x, image up = +z (the Mini's default)


def _plane(tilt_x_deg: float, tilt_z_deg: float, h: int = 120, w: int = 160) -> np.ndarray:
    """A face rising towards +z (image up) by tan(tilt_x) and towards +x by tan(tilt_z), mm."""
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    x, z = uu * MM_PER_PX[0], -vv * MM_PER_PX[1]
    return (0.5 + math.tan(math.radians(tilt_x_deg)) * z + math.tan(math.radians(tilt_z_deg)) * x).astype(np.float32)


@pytest.mark.parametrize("tilt", [(3.0, 0.0), (0.0, -2.0), (4.0, 1.5)])
def test_the_tilt_of_a_plane_is_its_slope_in_the_gripper_frame(tilt):
    hgt = _plane(*tilt)
    tx, tz = fit_tilt(hgt, np.ones(hgt.shape, bool), MM_PER_PX, MIRROR)
    assert tx == pytest.approx(tilt[0], abs=1e-3) and tz == pytest.approx(tilt[1], abs=1e-3)
    # a mount without the mirror: image up is -z, so the same image tilt is the opposite about x
    tx2, tz2 = fit_tilt(hgt, np.ones(hgt.shape, bool), MM_PER_PX, ((1.0, 0.0), (0.0, 1.0)))
    assert tx2 == pytest.approx(-tilt[0], abs=1e-3) and tz2 == pytest.approx(tilt[1], abs=1e-3)


def test_a_recess_in_the_contact_does_not_tilt_it():
    hgt = _plane(2.0, 0.0)
    hgt[:, 100:] -= 0.3  # a cut across one side of the face (a key's bitting, a gear's gap)
    tx, tz = fit_tilt(hgt, np.ones(hgt.shape, bool), MM_PER_PX, MIRROR)
    assert tx == pytest.approx(2.0, abs=0.05) and abs(tz) < 0.05
    assert fit_tilt(hgt, np.zeros(hgt.shape, bool), MM_PER_PX, MIRROR) == (0.0, 0.0)  # no contact: no tilt


def test_a_ball_press_gives_its_depth_and_contact_area():
    _, _, held = presses()
    monitor = ContactMonitor(calibration(), MIRROR)
    for p in held:
        stats, shape = monitor.measure(p.image, p.background)
        true_peak = float(p.height_mm.max())
        assert abs(stats.press_depth_mm - true_peak) < 0.1, (stats, true_peak)
        # the area is the real contact, not the skirt of gel pulled down around it: within 15 % of
        # the ball's geometric contact circle (measured 0.94-1.09x); the pressed gel is much more
        ball = math.pi * (p.contact_radius_px ** 2) * MM_PER_PX[0] * MM_PER_PX[1]
        assert abs(stats.contact_area_mm2 / ball - 1) < 0.15, (stats.contact_area_mm2, ball)
        assert shape.pressed.sum() > 1.4 * shape.contact.sum() and not (shape.contact & ~shape.pressed).any()
        assert abs(stats.tilt_x_deg) < 2 and abs(stats.tilt_z_deg) < 2  # a ball pressed straight in
        assert all(math.isfinite(v) for v in stats.record().values())


def test_the_drift_of_a_background_taken_before_the_grasp_is_removed():
    # the sensor settles differently at each closing (per-capture pattern, offset and gain): a
    # background from before the grasp then differs from the frame everywhere by a smooth drift
    # that the Poisson integration turns into false height over a large contact
    import torch
    from tkc_sim.presses import ball_press

    r = renderer()
    rng = np.random.default_rng(5)
    bg_before = r.render(torch.zeros((r.h + 2 * r.margin_px, r.w + 2 * r.margin_px)), rng)
    p = ball_press(r, 8.0, 0.6, (160, 120), rng, new_capture=True)  # a new capture state, as at a grasp
    calib = calibration()
    truth = float(p.height_mm.max())
    raw = stats_of(__import__("tkc.shape", fromlist=["reconstruct"]).reconstruct(p.image, bg_before, calib))
    fixed = ContactMonitor(calib, MIRROR).measure(p.image, bg_before)[0]
    assert abs(fixed.press_depth_mm - truth) < 0.1, (fixed, truth)
    assert abs(fixed.press_depth_mm - truth) < abs(raw.press_depth_mm - truth)
    # nothing in contact: the corrected background is the frame up to its noise
    flat = r.render(torch.zeros((r.h + 2 * r.margin_px, r.w + 2 * r.margin_px)), rng)
    assert np.abs(drift_corrected(flat, bg_before).astype(float) - flat).mean() < 2.0


def test_mismatch_names_the_depth_or_the_tilt_and_its_bound():
    m = ContactMonitor(calibration(), MIRROR)
    m.demo = ContactStats(0.50, 200.0, 0.5, -0.2)
    assert m.mismatch(ContactStats(0.80, 230.0, 1.0, 0.0), 0.5, 5.0) == ""
    why = m.mismatch(ContactStats(1.10, 230.0, 1.0, 0.0), 0.5, 5.0)
    assert why.startswith("the press depth is 1.10 mm against the demonstration's 0.50 mm") and "max_depth_change_mm=0.5" in why
    why = m.mismatch(ContactStats(0.5, 200.0, 0.5, 6.0), 0.5, 5.0)
    assert "tilted +6.0 deg about z against the demonstration's -0.2 deg" in why and "max_tilt_change_deg=5" in why
    assert m.mismatch(ContactStats(3.0, 200.0, 40.0, 0.0), None, None) == ""  # bounds off


def test_the_calibration_id_follows_the_model_not_the_file(tmp_path):
    c = calibration()
    c.save(tmp_path / "a.json")
    loaded = Calibration.load(tmp_path / "a.json")
    assert calibration_id(loaded) == calibration_id(c) and loaded.source == str(tmp_path / "a.json")
    other = Calibration.load(tmp_path / "a.json")
    other.model.coef = other.model.coef * 1.01
    assert calibration_id(other) != calibration_id(c)
    info = calibration_info(loaded)
    assert info["id"].startswith("sha256:") and info["source"] == str(tmp_path / "a.json")


class _Demo:
    def __init__(self, image, background, shape_calibration=None):
        self.image, self.background, self.shape_calibration = image, background, shape_calibration


def test_for_run_says_once_why_nothing_is_measured_or_that_the_calibration_differs():
    bg, cal, _ = presses()
    demo = _Demo(cal[0].image, bg)
    assert for_run(False, BuildContext(), demo, "sim") == (None, [])
    monitor, notes = for_run(True, BuildContext(), demo, "gelsight_mini")
    assert monitor is None and len(notes) == 1 and "sensor 'gelsight_mini' has no gel calibration" in notes[0]
    assert "sensor.calibration_file=CALIB" in notes[0]
    ctx = BuildContext(shared={SHARED_CALIBRATION: calibration})
    monitor, notes = for_run(True, ctx, _Demo(cal[0].image, None), "sim")
    assert monitor is None and "no no-contact frame" in notes[0]
    monitor, notes = for_run(True, ctx, demo, "sim")
    assert notes == [] and monitor.demo.press_depth_mm > 0.3
    same = _Demo(cal[0].image, bg, calibration_info(calibration()))
    assert for_run(True, ctx, same, "sim")[1] == []
    other = _Demo(cal[0].image, bg, {"id": "sha256:0123456789abcdef", "source": "old.json"})
    notes = for_run(True, ctx, other, "sim")[1]
    assert len(notes) == 1 and "differs from the one the demonstration was recorded with ('old.json'" in notes[0]


def test_another_sensors_demonstration_is_one_sentence():
    bg, cal, _ = presses()
    ctx = BuildContext(shared={SHARED_CALIBRATION: calibration})
    with pytest.raises(InputError, match="differs from the calibration's background"):
        for_run(True, ctx, _Demo(cal[0].image, np.full_like(bg, 30)), "sim")
    with pytest.raises(InputError, match="calibrate this sensor at this resolution"):
        for_run(True, ctx, _Demo(cal[0].image[:200], bg[:200]), "sim")


def _tilted_press(task: str, tilt_deg: tuple[float, float], rng: np.random.Generator):
    """``(image, background)`` of the task's object pressed 0.5 mm at the demonstrated grasp, tilted."""
    import torch

    from tkc.app import compose
    from tkc.geometry import SensorCalibration
    from tkc_sim.objects import build_object
    from tkc_sim.world import SimWorld

    r = renderer()
    world = SimWorld(build_object(compose("config", [f"task={task}"])["task"]["object"]),
                     SensorCalibration(mm_per_px=MM_PER_PX), rng)
    world.grasped, world.press_depth_mm, world.tilt_deg = True, 0.5, tilt_deg
    ind = world.indentation_mm(2, r.margin_px)
    return r.render(ind, rng), r.render(torch.zeros_like(ind), rng)


@pytest.mark.slow  # renders four tilted presses and the run's 8-press calibration (~30 s)
def test_a_ten_degree_tilt_reads_within_two_degrees_on_the_block_and_the_coin():
    # the plane is fitted to the pressed gel with symmetric trimming: the skirt beyond the tilted
    # face's shallow edge lies above the face's plane (block 10 deg about x read 4.9 before; with the
    # 6-press calibration of calibration() it reads 6.3: the slopes' model matters as much)
    rng = np.random.default_rng(3)
    monitor = ContactMonitor(run_calibration(), MIRROR)
    for task in ("block", "coin"):
        for tilt in ((10.0, 0.0), (0.0, 10.0)):
            stats = monitor.measure(*_tilted_press(task, tilt, rng))[0]
            assert abs(stats.tilt_x_deg - tilt[0]) < 2.0 and abs(stats.tilt_z_deg - tilt[1]) < 2.0, (task, tilt, stats)
