"""Algorithm 1 in the simulator: convergence across the +-5 mm range, bounds, refusals, crash safety."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from fault_helpers import strict_json
from tkc_testing import compose

from tkc import loop
from tkc.errors import HardwareError, SafetyError
from tkc.testing import assert_says


def _cfg(task, fixed, *more):
    return compose([f"task={task}", f"robot.fixed_offset={{x_mm: {fixed[0]}, z_mm: {fixed[1]}, theta_deg: {fixed[2]}}}", *more])


@pytest.mark.slow  # closed loop
@pytest.mark.parametrize("fixed", [(-4.5, -4.0, 0.0), (4.0, 3.5, 2.0), (0.0, -4.5, -2.5), (4.8, 0.0, 1.0), (-2.0, 4.5, 0.0)])
def test_gear_converges_from_across_the_range(tmp_path, fixed):
    s = loop.run(_cfg("gear", fixed), tmp_path, echo=lambda *_: None)
    assert s["status"] == "converged", s
    assert s["final_error_mm"] < 0.5 and s["success"]
    assert s["initial_error_mm"] > 3.0
    recs = [json.loads(l) for l in (tmp_path / "iterations.jsonl").read_text().splitlines()]
    assert len(recs) == s["iterations"] and recs[-1]["action"] == "stop"
    assert all((tmp_path / r["image"]).is_file() and (tmp_path / r["matches_figure"]).is_file() for r in recs)
    assert "command_sent" in recs[0] and "true_offset" in recs[0]


@pytest.mark.slow  # closed loop
@pytest.mark.parametrize("fixed", [(-2.5, 2.1, 0.7), (-3.7, 1.9, 2.7), (3.0, -1.0, 0.0), (4.2, -1.4, 1.4)])
def test_block_converges_when_a_corner_has_left_the_field(tmp_path, fixed):
    # the block's corners sit 1.2 mm inside the field: at these offsets one corner is out of view,
    # the paper's failure case; the mutual check drops it and a partial step brings it back
    s = loop.run(_cfg("block", fixed), tmp_path, echo=lambda *_: None)
    assert s["status"] == "converged" and s["final_error_mm"] < 0.5, s
    recs = [json.loads(l) for l in (tmp_path / "iterations.jsonl").read_text().splitlines()]
    assert any(r["partial"] or not all(r["valid"]) for r in recs[:-1])


@pytest.mark.slow  # closed loop
def test_step_beyond_bound_stops_without_moving(tmp_path, monkeypatch):
    from tkc_sim.robot import SimRobot

    moves = []
    monkeypatch.setattr(SimRobot, "move_relative", lambda self, c: moves.append(c))
    with pytest.raises(SafetyError, match="max_step_mm=1.0"):
        loop.run(_cfg("gear", (3.0, 2.0, 0.0), "safety.max_step_mm=1.0"), tmp_path, echo=lambda *_: None)
    assert moves == []
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "error" and "max_step_mm" in s["error"]
    assert json.loads((tmp_path / "iterations.jsonl").read_text())["action"] == "refused"


@pytest.mark.slow  # closed loop
def test_block_recovers_when_both_corners_left_the_view(tmp_path):
    # both top corners are outside the image: no keypoint can be matched; the whole contact still
    # shows where the block went, and the loop converges
    s = loop.run(_cfg("block", (4.4, -4.1, 0.0)), tmp_path / "on", echo=lambda *_: None)
    assert s["status"] == "converged" and s["final_error_mm"] < 0.5, s
    first = json.loads((tmp_path / "on" / "iterations.jsonl").read_text().splitlines()[0])
    assert first["kind"] in ("full", "ambiguous", "partial") and first["action"] == "shift"
    assert first["contact"]["verified"]
    off = loop.run(_cfg("block", (4.4, -4.1, 0.0), "pipeline.contact=false", "confidence.partial_steps=false"),
                   tmp_path / "off", echo=lambda *_: None)
    assert off["status"] == "refused" and off["total_motion"] == {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}


@pytest.mark.slow  # closed loop
def test_block_with_its_top_edge_out_of_view_takes_a_damped_step_then_converges(tmp_path):
    # top edge and corners out of view: only the side edges show, which do not constrain z. The
    # first estimate is a partial view (never a convergence): a damped step toward the most
    # cautious explanation brings the top edge into view, and the next grasps verify and converge
    s = loop.run(_cfg("block", (-2.35, -4.9, -1.7)), tmp_path, echo=lambda *_: None)
    recs = [json.loads(x) for x in (tmp_path / "iterations.jsonl").read_text().splitlines()]
    assert recs[0]["kind"] == "partial" and recs[0]["contact"]["partial_view"]
    assert "does not constrain z" in recs[0]["reason"] and "in view" in recs[0]["reason"]
    before, after = recs[0]["true_offset"], recs[1]["true_offset"]
    assert math.hypot(after["x_mm"], after["z_mm"]) < 0.6 * math.hypot(before["x_mm"], before["z_mm"])
    assert all(r["action"] != "stop" or r["kind"] == "full" for r in recs)
    assert s["status"] == "converged" and s["final_error_mm"] < 0.5, s


@pytest.mark.slow  # closed loop
def test_an_estimate_the_contact_does_not_verify_is_refused(tmp_path):
    s = loop.run(_cfg("block", (4.4, -4.1, 0.0), "pipeline.min_ncc=1.0"), tmp_path, echo=lambda *_: None)
    assert s["status"] == "refused" and "the contact does not match the demonstration" in s["reason"]
    assert s["total_motion"] == {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}


@pytest.mark.slow  # closed loop
def test_unconfident_step_is_refused(tmp_path):
    s = loop.run(_cfg("gear", (3.0, 2.0, 0.0), "confidence.min_score=1.01", "pipeline.contact=false",
                      "confidence.partial_steps=false"), tmp_path, echo=lambda *_: None)
    assert s["status"] == "refused" and re.search(r"only 0 of \d+ keypoints matched with score >= 1.01", s["reason"])
    assert s["iterations"] == 1 and s["total_motion"] == {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}


@pytest.mark.slow  # closed loop
def test_robot_error_stops_loop_and_keeps_the_record(tmp_path, monkeypatch):
    from tkc_sim.robot import SimRobot

    def fail(self, c):
        raise RuntimeError("communication_constraints_violation")

    monkeypatch.setattr(SimRobot, "move_relative", fail)
    with pytest.raises(HardwareError, match="communication_constraints_violation"):
        loop.run(_cfg("gear", (3.0, 2.0, 0.0)), tmp_path, echo=lambda *_: None)
    recs = (tmp_path / "iterations.jsonl").read_text().splitlines()
    assert len(recs) == 1 and json.loads(recs[0])["action"] == "shift"
    assert json.loads((tmp_path / "summary.json").read_text())["error_type"] == "HardwareError"
    assert (tmp_path / "demo" / "demo.json").is_file() and (tmp_path / "images" / "iter_000.png").is_file()


def test_a_signal_between_an_estimate_and_its_record_leaves_the_summary_counting_the_records_kept(tmp_path, monkeypatch):
    """A SIGTERM (KeyboardInterrupt) after iteration 1's estimate but before its record is written:
    summary.json counts the records in iterations.jsonl (before: it counted the cut iteration too)."""
    from tkc_sim.robot import SimRobot

    from tkc.errors import Interrupted

    real, calls = SimRobot.true_press, []

    def press(self):
        calls.append(1)
        if len(calls) == 2:  # iteration 1, between its estimate and its record
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(SimRobot, "true_press", press)
    with pytest.raises(Interrupted):
        loop.run(_cfg("gear", (3.0, 2.0, 0.0)), tmp_path, echo=lambda *_: None)
    recs = (tmp_path / "iterations.jsonl").read_text().splitlines()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert len(recs) == 1 and s["iterations"] == 1 and s["status"] == "interrupted"


@pytest.mark.slow  # closed loop (three runs)
def test_seed_makes_runs_reproducible(tmp_path):
    a = loop.run(compose(["task=gear", "seed=7"]), tmp_path / "a", echo=lambda *_: None)
    b = loop.run(compose(["task=gear", "seed=7"]), tmp_path / "b", echo=lambda *_: None)
    c = loop.run(compose(["task=gear", "seed=8"]), tmp_path / "c", echo=lambda *_: None)
    assert a["initial_true_offset"] == b["initial_true_offset"] and a["final_true_offset"] == b["final_true_offset"]
    assert a["initial_true_offset"] != c["initial_true_offset"]


@pytest.mark.slow  # closed loop
def test_the_contact_alone_determines_the_pose_when_no_keypoint_is_usable(tmp_path):
    # keypoints unusable (min_score unreachable): the whole-contact estimate still converges
    s = loop.run(_cfg("gear", (1.3, 0.8, 2.0), "confidence.min_score=1.01"), tmp_path, echo=lambda *_: None)
    assert s["status"] == "converged" and s["final_error_mm"] < 0.3, s
    first = json.loads((tmp_path / "iterations.jsonl").read_text().splitlines()[0])
    assert not any(first["used"]) and first["kind"] == "full"


@pytest.mark.slow  # closed loop (two one-iteration runs)
def test_run_takes_settings_and_a_plain_config_is_checked_once(tmp_path, monkeypatch):
    from tkc import settings

    cfg = _cfg("gear", (1.0, -0.5, 0.0), "loop.max_iters=1")
    calls = []
    real = settings.validate
    monkeypatch.setattr(settings, "validate", lambda c: calls.append(c) or real(c))
    a = loop.run(cfg, tmp_path / "dict", echo=lambda *_: None)
    assert len(calls) == 1  # the plain config: checked once, on entry (loop and safety included)
    s = real(cfg)  # checked here, not through the counting patch
    b = loop.run(s, tmp_path / "settings", echo=lambda *_: None)
    assert len(calls) == 1  # the Settings are used as they are
    drop = ("wall_s",)
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}
    assert a["iterations"] == 1 and json.loads((tmp_path / "settings" / "summary.json").read_text())["iterations"] == 1


def test_a_config_refused_on_entry_still_writes_the_summary(tmp_path):
    from tkc.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        loop.run(compose(["task=gear", "loop.tau_mm=-1"]), tmp_path, echo=lambda *_: None)
    assert_says(e, key="loop.tau_mm", value=-1, allowed="> 0")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "error" and s["error_type"] == "ConfigError" and "wall_s" in s
    assert not (tmp_path / "iterations.jsonl").exists() and not (tmp_path / "demo").exists()


def test_tkc_run_passes_the_settings_it_checked_to_the_loop(tmp_path, monkeypatch, capsys):
    from tkc import settings
    from tkc.cli import main

    seen = []

    def fake_run(cfg, out, extra=None, echo=print):
        seen.append(cfg)
        return {"status": "converged", "success": True, "iterations": 1}

    monkeypatch.setattr(loop, "run", fake_run)
    assert main(["run", "task=block", "seed=5", f"hydra.run.dir={tmp_path / 'out'}"]) == 0
    (s,) = seen
    assert isinstance(s, settings.Settings) and s.seed == 5 and s.task.name == "block"
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("tkc run: task=block descriptor=contact ") and " seed=5 -> " in out[0]
    assert out[-1] == "result: converged, success=True, iterations=1"


def _flat_plate(tmp_path):
    """A flat plate exactly as wide as the view: its two straight edges lie at the image's left and
    right borders, so nothing on it fixes z."""
    import numpy as np

    path = tmp_path / "plate.npy"
    np.save(path, np.zeros((400, 400)))
    return [f"task=heightmap", f"task.object.path={path}"]


@pytest.mark.slow  # closed loop (two runs)
def test_a_fresh_background_per_grasp_keeps_a_flat_plate_from_converging_off(tmp_path):
    # one background frame subtracted from goal and current puts its noise and drift into both at the
    # same pixels: they correlate at no motion, which pinned z at zero (2 mm off) without this
    s = loop.run(compose(_flat_plate(tmp_path) + ["seed=0"]), tmp_path / "fresh", echo=lambda *_: None)
    assert not s["converged"] or s["final_error_mm"] < 0.5, s
    recs = [json.loads(l) for l in (tmp_path / "fresh" / "iterations.jsonl").read_text().splitlines()]
    assert recs and all(r["background"] == "fresh" for r in recs)
    s = loop.run(compose(_flat_plate(tmp_path) + ["seed=0", "loop.fresh_background=false"]), tmp_path / "old",
                 echo=lambda *_: None)
    # the failure this guarded against (converged 2 mm off) needed the shared background and ECC's
    # refinement; with the cached aligner the verdict also finds z free here: neither mode converges off
    assert not s["converged"] or s["final_error_mm"] < 0.5, s
    recs = [json.loads(l) for l in (tmp_path / "old" / "iterations.jsonl").read_text().splitlines()]
    assert all("background" not in r for r in recs)


def test_an_open_finger_frame_showing_contact_is_not_used_as_background():
    from tkc.app import build_context, build_rig, obtain_demo
    from tkc.pipeline import build_pipeline

    cfg = compose(["task=gear"])
    ctx = build_context(cfg)
    sensor, robot = build_rig(cfg, ctx)
    pipe = build_pipeline(cfg, ctx)
    with sensor, robot:
        demo = obtain_demo(cfg["task"], sensor, robot, ctx.calibration)
        robot.release()
        open_frame = sensor.capture()
    pipe.set_goal(demo)
    assert pipe.untouched(open_frame)
    assert not pipe.untouched(demo.image)  # the goal itself shows contact
    ghost = open_frame.astype(float) + 0.3 * (demo.image.astype(float) - demo.background.astype(float))
    assert not pipe.untouched(ghost.clip(0, 255).astype("uint8"))  # a fading imprint: 30 % of the goal's contact
    assert not pipe.untouched(open_frame[:100])  # another size


@pytest.mark.slow  # closed loop
def test_a_weak_contact_still_gets_its_fresh_background(tmp_path):
    # the flat plate's goal shows only two faint edges: the open-finger frame must still count as untouched
    s = loop.run(compose(_flat_plate(tmp_path) + ["seed=1"]), tmp_path / "r", echo=lambda *_: None)
    recs = [json.loads(l) for l in (tmp_path / "r" / "iterations.jsonl").read_text().splitlines()]
    assert recs and all(r["background"] == "fresh" for r in recs), [r["background"] for r in recs]
    assert not s["converged"] or s["final_error_mm"] < 0.5, s


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_check_bounds_refuses_a_non_finite_step(bad):
    from tkc.settings import LoopSettings
    from tkc.types import Pose2D

    s = LoopSettings()
    for cmd in (Pose2D(bad, 0.0, 0.0), Pose2D(0.0, bad, 0.0), Pose2D(0.0, 0.0, bad)):
        with pytest.raises(SafetyError) as e:
            loop.check_bounds(cmd, Pose2D(), s)
        text = assert_says(e, says=["refusing a non-finite step", "a bug in tkc or a plugin", "nothing moved"])
        assert re.search(r"\(.*(nan|inf)", text), text


def test_a_non_finite_command_past_the_pipeline_never_reaches_the_robot(tmp_path, monkeypatch):
    """Defence in depth: a pipeline (here one without the finite guard of Pipeline.estimate) that
    hands a NaN command to the loop; move_relative (the hardware boundary) is never called."""
    from tkc_sim.robot import SimRobot
    from tkc.pipeline import Pipeline
    from tkc.types import Estimate, Pose2D

    class Unguarded(Pipeline):
        def estimate(self, image, goal_uv=None, matches=None, background=None):
            est = self._estimate(np.asarray(image), goal_uv, matches, background)
            return Estimate.of(Pose2D(math.nan, 1.0, 0.0), "full", matches=est.matches, residual_mm=0.0,
                               used=est.used, inliers=est.inliers)

    build = loop.build_pipeline

    def unguarded(cfg, context=None):
        p = build(cfg, context)
        return Unguarded(p.descriptor, p.correspondence, p.solver, p.settings, p.confidence)

    moves = []
    monkeypatch.setattr(SimRobot, "move_relative", lambda self, c: moves.append(c))
    monkeypatch.setattr(loop, "build_pipeline", unguarded)
    with pytest.raises(SafetyError, match="refusing a non-finite step"):
        loop.run(_cfg("gear", (3.0, 2.0, 0.0), "pipeline.contact=false"), tmp_path, echo=lambda *_: None)
    assert moves == []
    s = strict_json((tmp_path / "summary.json").read_text())  # standard JSON: no NaN token
    assert s["status"] == "error" and s["error_type"] == "SafetyError" and "non-finite step" in s["error"]
    rec = strict_json((tmp_path / "iterations.jsonl").read_text())
    assert rec["action"] == "refused" and rec["command"]["x_mm"] is None and "command_sent" not in rec


def _records(run_dir):
    return [json.loads(x) for x in (run_dir / "iterations.jsonl").read_text().splitlines()]


@pytest.mark.slow  # closed loop
def test_every_iteration_records_the_gels_press_depth_area_and_tilt_close_to_the_simulators(tmp_path):
    lines = []
    s = loop.run(_cfg("gear", (2.0, -1.5, 1.0), "robot.press_depth_mm=[0.35, 0.65]"), tmp_path, echo=lines.append)
    assert s["status"] == "converged", s
    recs = _records(tmp_path)
    for r in recs:
        values = [r[k] for k in ("press_depth_mm", "contact_area_mm2", "tilt_x_deg", "tilt_z_deg")]
        assert all(isinstance(v, float) and math.isfinite(v) for v in values), r
        # the simulator's truth: this grasp's press depth (the gear's face is its top), no tilt
        assert abs(r["press_depth_mm"] - r["true_press_depth_mm"]) < 0.15, r
        assert r["true_tilt_x_deg"] == r["true_tilt_z_deg"] == 0.0
        assert abs(r["tilt_x_deg"]) < 3 and abs(r["tilt_z_deg"]) < 3 and 100 < r["contact_area_mm2"] < 76.8 * 4.1
        assert r["timings_s"]["shape"] > 0
    assert s["demo_contact"]["press_depth_mm"] > 0.2 and "contact_notes" not in s
    assert sum(" | press " in x and " mm^2, tilt x " in x for x in lines) == len(recs)
    demo = json.loads((tmp_path / "demo" / "demo.json").read_text())
    assert demo["shape_calibration"]["source"] == "simulator" and demo["shape_calibration"]["id"].startswith("sha256:")


@pytest.mark.slow  # three closed-loop runs
def test_a_regrasp_at_another_press_depth_is_refused_not_estimated_through(tmp_path, monkeypatch):
    loop.run(_cfg("gear", (1.5, 1.0, 0.0), "robot.press_depth_mm=0.3", "loop.max_iters=1"), tmp_path / "demo",
             echo=lambda *_: None)
    from tkc_sim.robot import SimRobot

    moves = []
    monkeypatch.setattr(SimRobot, "move_relative", lambda self, c: moves.append(c))
    deep = ["robot.press_depth_mm=1.0", f"task.demo={tmp_path / 'demo' / 'demo'}", "loop.max_depth_change_mm=0.5"]
    s = loop.run(_cfg("gear", (1.5, 1.0, 0.0), *deep), tmp_path / "deep", echo=lambda *_: None)
    assert s["status"] == "refused" and s["iterations"] == 1, s
    assert s["reason"].startswith("the re-grasp did not reproduce the grasp: the press depth is "), s["reason"]
    assert "loop.max_depth_change_mm=0.5" in s["reason"] and "nothing moved" in s["reason"]
    rec, = _records(tmp_path / "deep")
    assert rec["action"] == "refused" and "command_sent" not in rec and moves == []
    assert rec["press_depth_mm"] - s["demo_contact"]["press_depth_mm"] > 0.5
    # the same grasp with the bound off is estimated and stepped on
    s = loop.run(_cfg("gear", (1.5, 1.0, 0.0), *deep, "loop.max_depth_change_mm=null", "loop.max_iters=1"),
                 tmp_path / "off", echo=lambda *_: None)
    assert _records(tmp_path / "off")[0]["action"] == "shift" and len(moves) == 1


@pytest.mark.slow  # two closed-loop runs
def test_a_tilted_regrasp_is_refused_and_without_contact_stats_nothing_is_measured(tmp_path):
    tilted = ["robot.press_tilt_deg={x_deg: 10.0, z_deg: 0.0}", "loop.max_tilt_change_deg=1.0"]
    s = loop.run(_cfg("block", (1.0, -1.0, 0.0), *tilted), tmp_path / "on", echo=lambda *_: None)
    assert s["status"] == "refused" and "the contact is tilted" in s["reason"] and "about x" in s["reason"], s
    rec = _records(tmp_path / "on")[0]
    assert rec["true_tilt_x_deg"] == 10.0 and rec["tilt_x_deg"] - s["demo_contact"]["tilt_x_deg"] > 1.0
    s = loop.run(_cfg("block", (1.0, -1.0, 0.0), *tilted, "loop.contact_stats=false", "loop.max_iters=1"),
                 tmp_path / "off", echo=lambda *_: None)
    rec = _records(tmp_path / "off")[0]
    assert rec["action"] == "shift" and "press_depth_mm" not in rec and "demo_contact" not in s
