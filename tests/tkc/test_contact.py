"""tkc.contact in the simulator: verified, precise estimates on objects whose contact determines
the pose; ambiguity detected on objects whose contact does not; refusal of a foreign image; and
never a convergence on an ambiguous object."""
from __future__ import annotations

import json
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from tkc_classic.verify import direction_name
from tkc_testing import REPO, compose

from tkc import alignment as al
from tkc import loop
from tkc.app import build_context, build_rig, obtain_demo
from tkc.contact import ContactEstimator
from tkc.registration import distinct
from tkc.types import Pose2D


@contextmanager
def _rig(task: str, seed: int = 0, extra: tuple[str, ...] = ()):
    """The simulated sensor and robot of ``task``, connected, and its demonstration."""
    cfg = compose([f"task={task}", f"seed={seed}", *extra])
    ctx = build_context(cfg)
    sensor, robot = build_rig(cfg, ctx)
    with sensor, robot:
        yield obtain_demo(cfg["task"], sensor, robot, ctx.calibration), sensor, robot


def _scene(task: str, offsets: list[Pose2D], seed: int = 0, extra: tuple[str, ...] = ()):
    """(demo, [(image, true dP), ...]) rendered at exact gripper offsets."""
    with _rig(task, seed, extra) as (demo, sensor, robot):
        shots = []
        for p in offsets:
            robot.release()
            robot.world.offset = p
            robot.grasp(0.0)
            shots.append((sensor.capture(), robot.true_offset()))
    return demo, shots


def _estimator(demo) -> ContactEstimator:
    ce = ContactEstimator(demo.calibration)
    ce.set_goal(demo.image, demo.background)
    return ce


@pytest.mark.parametrize("task", ["gear", "coin", "pads"])
def test_determined_objects_are_verified_and_precise_under_rotation(task):
    demo, shots = _scene(task, [Pose2D(2.7, -3.1, 6.5), Pose2D(-4.2, 1.5, -7.0)])
    ce = _estimator(demo)
    for image, truth in shots:
        r = ce.estimate(image)
        want = truth.inverse()  # the object's motion goal -> current
        assert r.verified and not r.ambiguous, r.reason
        assert math.hypot(r.best.pose.x_mm - want.x_mm, r.best.pose.z_mm - want.z_mm) < 0.05
        assert abs(r.best.pose.theta_deg - want.theta_deg) < 0.3


def test_a_regular_pad_array_one_period_off_is_ambiguous():
    demo, shots = _scene("grid", [Pose2D(2.0, 0.0, 0.0), Pose2D(1.3, 2.4, 1.0)])
    ce = _estimator(demo)
    for image, _ in shots:
        r = ce.estimate(image)
        assert r.verified and r.ambiguous and r.runner_up is not None
        assert "only up to its period" in r.reason and r.repeat_rivals >= 1  # the array repeats itself
        # a new view cannot tell repeats apart: no damped step; no translation is constrained
        assert r.cautious_pose is None and r.translation_free
    # without the repeat test the score margin still finds the period: separate explanations, a
    # damped step toward the least-motion one (never a convergence)
    margin = ContactEstimator(demo.calibration, repeats=False)
    margin.set_goal(demo.image, demo.background)
    for image, _ in shots:
        r = margin.estimate(image)
        assert r.verified and r.ambiguous and "does not constrain" in r.reason
        explanations = [r.best.pose] + [h.pose for h in r.candidates[1:] if distinct(h, r.best, margin.context)]
        least = min(p.norm_mm for p in explanations)
        assert r.cautious_pose is not None and r.cautious_pose.norm_mm <= 0.5 * least + 1e-9
        assert r.cautious_pose.norm_mm <= 0.5 * r.best.pose.norm_mm + 1e-9
    off = ContactEstimator(demo.calibration, cautious_steps=False, repeats=False)  # the ablation
    off.set_goal(demo.image, demo.background)
    r = off.estimate(shots[0][0])
    assert r.ambiguous and r.cautious_pose is None


@pytest.mark.parametrize("task", ["gear", "block", "key", "text", "coin", "pads"])
def test_objects_whose_contact_determines_the_pose_have_no_repeats(task):
    demo, _ = _scene(task, [])
    assert _estimator(demo).repeats == []  # a straight edge or a near-repeat is not a period


def test_a_lattice_of_studs_is_ambiguous_one_period_away_whatever_the_score_gap():
    demo, shots = _scene("studs", [Pose2D(1.5, -2.0, 3.0), Pose2D(-3.0, 2.5, -4.0), Pose2D(0.1, 0.1, 0.0)])
    ce = _estimator(demo)
    periods = sorted({round(math.hypot(*np.asarray(r.shift_px) * demo.calibration.mm_per_px), 1) for r in ce.repeats})
    assert periods and periods[0] == pytest.approx(8.0, abs=0.3)  # the 8 mm pitch
    for image, _ in shots:
        r = ce.estimate(image)
        assert r.verified and r.ambiguous and r.repeat_rivals >= 1, r.reason
        assert "repeats itself" in r.reason and "pipeline.max_shift_mm" in r.reason
    ablation = ContactEstimator(demo.calibration, repeats=False)
    ablation.set_goal(demo.image, demo.background)
    assert ablation.repeats == []
    narrow = ContactEstimator(demo.calibration, max_shift_mm=3.5)  # the grasp is known to within half a period
    narrow.set_goal(demo.image, demo.background)
    r = narrow.estimate(shots[2][0])
    assert narrow.repeats == [] and r.verified and not r.ambiguous, r.reason


def test_straight_ridges_leave_the_along_ridge_direction_unconstrained():
    demo, shots = _scene("thread", [Pose2D(0.3, 0.2, 0.0)])
    r = _estimator(demo).estimate(shots[0][0])
    assert r.ambiguous and "does not constrain" in r.reason
    assert r.unconstrained_dir is not None
    assert r.cautious_pose is None  # anywhere along the ridges: only the constrained directions move


def test_no_contact_is_refused_with_a_reason():
    demo, _ = _scene("gear", [])
    r = _estimator(demo).estimate(demo.background)
    assert not r.verified and r.best is None or r.best.ncc < 0.4
    assert "contact" in r.reason


def test_a_faint_relief_is_verified_only_where_correct_and_otherwise_refused_as_no_better_than_chance():
    # 0.1-0.4 mm smooth bumps under the simulator's per-grasp pattern: the true pose correlates
    # barely above phase-randomised surrogates of the goal (0.2-0.47 against 0.19)
    demo, shots = _scene("relief", [Pose2D(2.0, -1.5, 1.0), Pose2D(-3.0, 2.0, -2.0), Pose2D(4.0, 4.0, 3.0)])
    ce = _estimator(demo)
    outcomes = set()
    for image, truth in shots:
        r = ce.estimate(image)
        want = truth.inverse()
        if r.verified:
            assert math.hypot(r.best.pose.x_mm - want.x_mm, r.best.pose.z_mm - want.z_mm) < 0.1
        elif r.best is not None and r.best.ncc < ce.chance + ce.context.chance_margin:
            assert "no better than chance" in r.reason and f"{ce.chance:.2f} by chance" in r.reason
            outcomes.add("chance")
    assert "chance" in outcomes


def test_a_view_showing_little_of_the_goal_gives_a_damped_step_toward_it_never_a_verified_pose():
    # the block moved ~5 mm so that its top edge and corners leave the view: one straight edge
    # shows, which cannot verify the pose; the step is half the most cautious explanation
    demo, shots = _scene("block", [Pose2D(2.84, -4.57, 1.97), Pose2D(0.5, -5.0, 0.0)])
    ce = _estimator(demo)
    for image, truth in shots:
        r = ce.estimate(image)
        want = truth.inverse()
        assert r.partial_view and not r.ambiguous, r.reason
        assert "brings more of it into view" in r.reason and "in view" in r.reason
        p = r.partial_pose
        assert p is not None and p.norm_mm <= 0.5 * r.best.pose.norm_mm + 1e-9
        # the step goes toward the truth: what is left afterwards is smaller than the offset now
        left = math.hypot(want.x_mm - p.x_mm, want.z_mm - p.z_mm)
        assert left < 0.75 * math.hypot(want.x_mm, want.z_mm), (p, want)


def test_a_partial_view_is_a_partial_estimate_in_the_pipeline():
    from tkc.pipeline import build_pipeline

    demo, shots = _scene("block", [Pose2D(2.84, -4.57, 1.97)])
    cfg = compose(["task=block"])
    pipe = build_pipeline(cfg)
    pipe.set_goal(demo)
    est = pipe.estimate(shots[0][0])
    assert est.kind == "partial" and est.partial
    assert est.command == est.contact.partial_pose


@pytest.mark.slow
def test_the_block_far_off_converges_through_partial_views(tmp_path):
    # stress seed 17: the block starts 5.4 mm off with only 8 % of its goal contact in view
    # (refused before partial views); it now converges, never on a partial estimate
    cfg = compose(["task=block", "seed=17", "+experiment=stress"])
    s = loop.run(cfg, tmp_path / "r", echo=lambda *_: None)
    recs = [json.loads(x) for x in (tmp_path / "r" / "iterations.jsonl").read_text().splitlines()]
    assert recs[0]["kind"] == "partial" and recs[0]["contact"]["partial_view"]
    assert s["status"] == "converged" and s["success"], s
    assert recs[-1]["kind"] == "full"


def _surrogate(demo, seed: int) -> np.ndarray:
    """A structure-free image with the goal's contact spectrum: the background plus the goal's
    difference image with random Fourier phases."""
    d = demo.image.astype(np.float32) - demo.background
    f = np.fft.rfft2(d, axes=(0, 1))
    phase = np.exp(1j * np.random.default_rng(seed).uniform(0, 2 * np.pi, f.shape[:2]))[..., None]
    return np.clip(demo.background + np.fft.irfft2(f * phase, s=d.shape[:2], axes=(0, 1)), 0, 255).astype(np.uint8)


def test_the_verification_floor_rises_to_the_goal_s_chance_level():
    floors = {}
    for task in ("gear", "block", "key"):
        demo, _ = _scene(task, [])
        ce = _estimator(demo)
        floors[task] = ce.ncc_floor
        assert ce.ncc_floor == max(ce.context.min_ncc, ce.chance + ce.context.chance_margin)
    # edge-dominated contacts correlate with unrelated images far more than a textured gear
    assert floors["gear"] == pytest.approx(0.4) and floors["block"] > 0.45 and floors["key"] > 0.45


@pytest.mark.parametrize("task", ["block", "key", "text"])
def test_an_image_with_the_goal_s_spectrum_but_no_structure_is_never_verified_as_a_pose(task):
    # without the chance floor (chance_margin >= 1) one of these verifies as a full block pose
    demo, _ = _scene(task, [])
    ce = _estimator(demo)
    for seed in range(100, 108):
        r = ce.estimate(_surrogate(demo, seed))
        assert not (r.verified and not r.ambiguous and not r.partial_view), (seed, r.record())
        if not r.verified and r.best is not None and ce.context.min_ncc <= r.best.ncc < ce.ncc_floor:
            assert "by chance" in r.reason


@pytest.mark.parametrize("shift", [(12.3, -7.6), (-30.45, 20.7)])
def test_the_full_resolution_polish_recovers_a_sub_pixel_shift_of_a_real_imprint(shift):
    # a real GelSight Mini ball press moved by a known sub-pixel shift: within 0.06 px with the
    # polish, about twice that without it
    import cv2

    from tkc.geometry import SensorCalibration
    from tkc_sim.check import DATA

    bg = np.load(DATA / "gelsight_mini_taxim.npz")["background"]
    press = np.load(DATA / "gelsight_mini_balls.npz")["imgs"][3]
    diff = press.astype(np.float32) - bg
    moved = cv2.warpAffine(diff, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (320, 240),
                           flags=cv2.INTER_CUBIC, borderValue=0)
    current = np.clip(bg + moved + np.random.default_rng(4).normal(0, 1.0, diff.shape), 0, 255).astype(np.uint8)
    errors = {}
    for polish in (False, True):
        ce = ContactEstimator(SensorCalibration(), max_rotation_deg=0.5, theta_step_deg=0.5, polish=polish)
        ce.set_goal(press, bg)
        r = ce.estimate(current)
        assert r.verified
        errors[polish] = math.hypot(r.best.warp[0, 2] - shift[0], r.best.warp[1, 2] - shift[1])
    assert errors[True] < 0.06 and errors[True] < errors[False]


def _two_grasps(task: str, start: Pose2D, seed: int = 0):
    """(demo, first image, command, second image): the gripper at ``start``, then moved by the
    first image's best estimate (as the loop would), re-grasped and imaged again."""
    with _rig(task, seed) as (demo, sensor, robot):
        robot.release()
        robot.world.offset = start
        robot.grasp(0.0)
        first = sensor.capture()
        ce = _estimator(demo)
        command = ce.estimate(first).best.pose
        robot.release()
        robot.move_relative(command)
        robot.grasp(0.0)
        second = sensor.capture()
    return demo, first, command, second


def test_a_period_of_a_regular_array_stays_ambiguous_with_the_previous_grasp_as_evidence():
    demo, first, command, second = _two_grasps("grid", Pose2D(2.6, -1.3, 1.0))
    ce = _estimator(demo)
    ce.estimate(first)
    ce.moved(command)
    r = ce.estimate(second)
    assert r.verified and r.ambiguous, r.record()  # every period explains both views alike


@pytest.mark.slow
def test_the_previous_grasp_rejects_a_rival_it_explained_clearly_worse(tmp_path):
    # stress seed 29 on the key: the first grasp is ambiguous along the shaft (a rival 3.2 mm
    # away); at the second the rival is elsewhere (8.9 mm away), and carried back to the first
    # view it explains it clearly worse: dismissed, and the run converges (before: ambiguous)
    cfg = compose(["task=key", "seed=29", "+experiment=stress"])
    s = loop.run(cfg, tmp_path / "r", echo=lambda *_: None)
    recs = [json.loads(x) for x in (tmp_path / "r" / "iterations.jsonl").read_text().splitlines()]
    assert recs[0]["kind"] == "ambiguous" and recs[0]["contact"]["dismissed_by_previous_grasp"] == 0
    assert any(r["contact"]["dismissed_by_previous_grasp"] > 0 for r in recs[1:])
    assert s["status"] == "converged" and s["success"], s


def test_direction_names():
    assert direction_name((1.0, 0.05)) == "x" and direction_name((-0.1, -1.0)) == "z"
    assert direction_name((0.7071, 0.7071)).startswith("the direction")


def test_the_default_configuration_has_no_per_task_estimation_hints():
    for f in sorted((REPO / "conf" / "task").glob("*.yaml")):
        text = f.read_text()
        assert "\npipeline:" not in text and "\nconfidence:" not in text, f.name


@pytest.mark.slow
@pytest.mark.parametrize("task", ["thread", "grid", "studs"])
def test_an_ambiguous_object_is_never_reported_converged(task, tmp_path):
    for seed in range(3):
        cfg = compose([f"task={task}", f"seed={seed}", "+experiment=stress"])
        s = loop.run(cfg, tmp_path / f"{seed}", echo=lambda *_: None)
        assert not s["converged"], s
        assert s["status"] in ("ambiguous", "refused", "max_iters")
        if s["status"] == "ambiguous":
            assert "does not constrain" in s["reason"] or "only up to its period" in s["reason"]
        recs = [json.loads(x) for x in (tmp_path / f"{seed}" / "iterations.jsonl").read_text().splitlines()]
        assert all(r["kind"] != "full" or r["action"] != "stop" for r in recs)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["pads", "coin"])
def test_closed_loop_converges_precisely_on_a_new_object(task, tmp_path):
    cfg = compose([f"task={task}", "seed=1"])
    s = loop.run(cfg, tmp_path / "r", echo=lambda *_: None)
    assert s["status"] == "converged" and s["success"] and s["final_error_mm"] < 0.25


@pytest.mark.parametrize("shift", [(-60, 35), (72, -50), (10, 70)])
def test_real_gelsight_contact_moved_across_the_sensor(shift):
    # a real GelSight Mini ball press (shipped with tkc_sim) moved by a known shift over the real
    # background, with fresh sensor noise: recovered to a fraction of a pixel (a ball does not
    # show rotation, so the search is translation-only here)
    import cv2

    from tkc.geometry import SensorCalibration
    from tkc_sim.check import DATA

    bg = np.load(DATA / "gelsight_mini_taxim.npz")["background"]
    press = np.load(DATA / "gelsight_mini_balls.npz")["imgs"][3]
    diff = press.astype(np.float32) - bg
    moved = cv2.warpAffine(diff, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (320, 240), borderValue=0)
    current = np.clip(bg + moved + np.random.default_rng(4).normal(0, 1.0, diff.shape), 0, 255).astype(np.uint8)
    ce = ContactEstimator(SensorCalibration(), max_rotation_deg=0.5, theta_step_deg=0.5)
    ce.set_goal(press, bg)
    r = ce.estimate(current)
    assert r.verified
    w = r.best.warp
    assert abs(w[0, 2] - shift[0]) < 0.5 and abs(w[1, 2] - shift[1]) < 0.5


def test_a_rotationally_symmetric_contact_reports_theta_free():
    # a washer centred on the grasp: x and z are fixed by the contact, the rotation is not
    offsets = [Pose2D(1.5, -2.0, 6.0), Pose2D(-2.5, 1.0, -7.5), Pose2D(0.8, 2.2, 3.0)]
    demo, shots = _scene("washer", offsets)
    ce = _estimator(demo)
    for image, truth in shots:
        r = ce.estimate(image)
        assert r.verified and not r.ambiguous and r.theta_free, r.reason
        assert "does not constrain the rotation" in r.reason
        assert r.best.pose.theta_deg == pytest.approx(0.0, abs=1e-6)  # no rotation is claimed
        # the symmetry centre's motion: the washer's centre goes where the object moved it
        c = np.array(r.symmetry_center_px)
        want = al.pose_to_warp(truth.inverse(), demo.calibration) @ np.array([*c, 1.0])
        got = r.best.warp @ np.array([*c, 1.0])
        assert np.hypot(*(got - want)) * float(np.mean(demo.calibration.mm_per_px)) < 0.08


def test_a_textured_contact_is_not_theta_free():
    demo, shots = _scene("gear", [Pose2D(1.0, -1.0, 5.0), Pose2D(-1.5, 0.5, -4.0)])
    ce = _estimator(demo)
    for image, _ in shots:
        r = ce.estimate(image)
        assert r.verified and not r.theta_free and not r.ambiguous, r.reason


def test_a_straight_pattern_off_the_axes_reports_its_free_direction():
    # bars of random widths 6 degrees off the z axis: free along (-sin 6, cos 6) in (x, z)
    demo, shots = _scene("bars", [Pose2D(1.0, 2.0, -2.0), Pose2D(-2.0, -1.5, -3.0)])  # bars at 8 and 9 deg in view
    ce = _estimator(demo)
    for image, truth in shots:
        r = ce.estimate(image)
        assert r.ambiguous and r.unconstrained_dir is not None, r.reason
        t = math.radians(6.0 + truth.inverse().theta_deg)  # the bars in the current view turn with the object
        along = np.array([-math.sin(t), math.cos(t)])
        cos = abs(float(np.dot(r.unconstrained_dir, along)))
        assert math.degrees(math.acos(min(cos, 1.0))) < 5.0, (r.unconstrained_dir, along)
        assert "the direction (" in r.reason and "deg from z" in r.reason, r.reason  # named, not rounded to "z"
        assert "period" not in r.reason  # a continuum, not a repeat


@pytest.mark.slow  # closed loop, three runs
def test_a_washer_converges_in_x_z_with_theta_free_and_never_claims_a_rotation(tmp_path):
    for seed in range(3):
        cfg = compose(["task=washer", "+experiment=stress", f"seed={seed}"])
        s = loop.run(cfg, tmp_path / f"run{seed}", echo=lambda *_: None)
        assert s["status"] == "converged" and s["theta_free"] and s["theta"] == "free", s
        assert s["success"] and s["final_error_mm"] < 0.5, s
        recs = [json.loads(l) for l in (tmp_path / f"run{seed}" / "iterations.jsonl").read_text().splitlines()]
        assert recs[-1]["theta_free"] and recs[-1]["displacement"]["theta_deg"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("depth_mm", [0.3, 0.7])
def test_a_flat_face_whose_contact_grows_with_the_press_verifies_at_every_depth(depth_mm):
    # the hexagonal head: at 0.3 mm only its raised letters touch, at 0.7 mm the whole face does
    # (the demonstration is pressed 0.5 mm); the right pose must verify at either depth
    with _rig("hexhead") as (demo, sensor, robot):
        robot.world.press_depth_range_mm = (depth_mm, depth_mm)
        shots = []
        for p in (Pose2D(1.8, -2.4, 4.0), Pose2D(-3.0, 1.2, -6.0)):
            robot.release()
            robot.world.offset = p
            robot.grasp(0.0)
            assert robot.world.press_depth_mm == pytest.approx(depth_mm)
            shots.append((sensor.capture(), robot.true_offset()))
    ce = _estimator(demo)
    for image, truth in shots:
        r = ce.estimate(image)
        want = truth.inverse()
        assert r.verified and not r.ambiguous, r.reason
        assert math.hypot(r.best.pose.x_mm - want.x_mm, r.best.pose.z_mm - want.z_mm) < 0.1
        assert abs(r.best.pose.theta_deg - want.theta_deg) < 0.5


def _fine_gear(path: Path) -> Path:
    """A spur gear's face seen whole, 36 teeth (10 deg apart), as a height map (mm, 0.05 mm/px)."""
    v, u = np.mgrid[0:680, 0:880]
    x, z = (u - 440) * 0.05, -(v - 340) * 0.05
    r, ang = np.hypot(x, z), np.arctan2(z, x)
    teeth = 6.6 + 0.6 * np.clip(2.5 * np.cos(36 * ang), -1.0, 1.0)
    import cv2

    np.save(path, cv2.GaussianBlur(np.where((r < teeth) & (r > 2.0), 0.0, -1.5), (0, 0), 1.0).astype(np.float32))
    return path


def test_a_gear_seen_whole_is_theta_free_up_to_one_tooth(tmp_path):
    # one tooth on (10 deg) the gear matches itself inside the rotation prior: x and z are verified,
    # theta only up to that turn -- never a claimed rotation (it converged 10 deg off before)
    extra = ("task=heightmap", f"task.object.path={_fine_gear(tmp_path / 'gear.npy')}", "task.object.mm_per_px=0.05")
    demo, shots = _scene("heightmap", [Pose2D(1.5, -2.0, 6.0), Pose2D(-2.5, 1.0, -7.5)], extra=extra)
    ce = _estimator(demo)
    assert sorted(round(abs(phi)) for _, phi in ce.evidence.turns) == [10, 10]
    for image, truth in shots:
        r = ce.estimate(image)
        want = truth.inverse()
        assert r.verified and not r.ambiguous and r.theta_free, r.reason
        assert r.symmetry_turn_deg == pytest.approx(10.0, abs=0.5) and "turned by 10.0 deg" in r.reason
        assert r.best.pose.theta_deg == pytest.approx(0.0, abs=1e-6)
        assert math.hypot(r.best.pose.x_mm - want.x_mm, r.best.pose.z_mm - want.z_mm) < 0.05  # centred: x, z exact


def test_a_gear_one_tooth_on_inside_the_prior_is_ambiguous_not_converged():
    # the simulator's gear (20 teeth, 18 deg; its centre 12 mm below the view): turned 8.9 deg, the
    # pose one tooth on (+9.1 deg, 3.8 mm away) lies inside the +-10 deg prior and explains the image
    # too; turned 2 deg, the tooth on either side is outside the prior and the pose is verified
    demo, shots = _scene("gear", [Pose2D(2.0, 2.0, 9.0), Pose2D(0.5, 0.5, 2.0)])
    ce = _estimator(demo)
    assert sorted(round(abs(phi)) for _, phi in ce.evidence.turns) == [18, 18]
    far, near = (ce.estimate(image) for image, _ in shots)
    assert far.ambiguous and not far.theta_free and "rotational period" in far.reason, far.reason
    assert "pipeline.max_rotation_deg below that" in far.reason
    assert near.verified and not near.ambiguous and not near.theta_free, near.reason


def test_a_textured_contact_has_no_turned_repeats():
    for task in ("key", "washer"):  # a washer matches itself at every turn: the eigen-probes' case, not a repeat
        with _rig(task) as (demo, _, _):
            pass
        assert _estimator(demo).evidence.turns == ()
