"""The run log and the console reporter as observers of the loop's events: the lines and the
records they make of a fake event stream, and a sink's failure stopping the run (unlike a viz
observer's)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from tkc import events as ev
from tkc.console import ConsoleObserver, iteration_line
from tkc.runlog import RunLog, RunLogObserver, figure_path
from tkc.types import Estimate, Matches, Pose2D


def _estimate(x=1.0, z=-0.5, th=0.0, kind="full", reason=""):
    m = Matches(goal_uv=np.array([[10.0, 20.0], [30.0, 40.0]]), current_uv=np.array([[12.0, 21.0], [33.0, 41.0]]),
                scores=np.array([0.931, 0.9]))
    return Estimate.of(Pose2D(x, z, th).inverse(), kind, matches=m, residual_mm=0.01, reason=reason)


def _iteration(i, outcome, est, truth=None, record=None, reason=None):
    rec = dict(record or {"iteration": i, "action": "x"})
    if truth is not None:
        rec.setdefault("estimate_error_mm", 0.1234)
    return ev.Iteration(i, est, rec, outcome, truth, est.kind, reason)


def test_the_console_prints_one_line_per_iteration_as_the_loop_did():
    lines: list[str] = []
    con = ConsoleObserver(echo=lines.append)
    full, part, amb = _estimate(), _estimate(kind="partial"), _estimate(kind="ambiguous")
    truth = Pose2D(1.1, -0.4, 0.5)
    for e in [ev.Capture(0, np.zeros((4, 4, 3))),  # other events print nothing
              _iteration(0, "shift", full),
              _iteration(1, "shift", part, truth),
              _iteration(2, "shift", amb),
              _iteration(3, "refused", _estimate(kind="refused"), reason="scores below min_score"),
              _iteration(4, "ambiguous", amb, reason="the contact leaves x free"),
              _iteration(5, "bound", full, reason="refusing a step ..."),
              _iteration(6, "converged", full, truth),
              ev.Result({"status": "converged"})]:
        con.handle(e)
    d = full.displacement
    head = (f"dP = ({d.x_mm:+.3f} mm, {d.z_mm:+.3f} mm, {d.theta_deg:+.2f} deg) |dP| = {d.norm_mm:.3f} mm "
            f"scores [0.93 0.9 ]")
    assert lines == [
        f"iter 0: {head} -> release, shift, re-grasp",
        f"iter 1: {head} | true (+1.100, -0.400, +0.50) err 0.123 mm -> partial (translation-only) step",
        f"iter 2: {head} -> step along the constrained directions only (ambiguous)",
        f"iter 3: {head} -> refused (scores below min_score)",
        f"iter 4: {head} -> ambiguous (the contact leaves x free)",
        f"iter 5: {head} -> refused (bound)",
        f"iter 6: {head} | true (+1.100, -0.400, +0.50) err 0.123 mm -> converged",
    ]
    assert head == "dP = (+1.000 mm, -0.500 mm, +0.00 deg) |dP| = 1.118 mm scores [0.93 0.9 ]"
    assert iteration_line(_iteration(7, "converged", full)) == f"iter 7: {head} -> converged"
    view = _estimate(kind="partial", reason="only 8% of the goal's contact is in view")
    assert iteration_line(_iteration(8, "shift", view)) == (
        f"iter 8: {head} -> partial step (only 8% of the goal's contact is in view)")


def test_the_run_log_writes_the_demo_figures_and_records_of_the_events(tmp_path):
    from tkc.demo import Demonstration
    from tkc.geometry import SensorCalibration

    log = RunLogObserver(RunLog(tmp_path))
    img = np.full((48, 64, 3), 120, np.uint8)
    demo = Demonstration(image=img, keypoints_uv=np.array([[10.0, 20.0], [30.0, 40.0]]), gripper_width_mm=12.0,
                         calibration=SensorCalibration(image_size=(48, 64)), task="t")
    est = _estimate()
    recs = [{"iteration": 0, **est.record(), "image": figure_path("images", 0),
             "matches_figure": figure_path("matches", 0), "action": "shift", "command_sent": {"x_mm": -1.0}},
            {"iteration": 1, **est.record(), "image": figure_path("images", 1),
             "matches_figure": figure_path("matches", 1), "action": "stop"}]
    for e in [ev.Demonstration(demo),
              ev.Capture(0, img), ev.Estimated(0, img, est, img), _iteration(0, "shift", est, record=recs[0]),
              ev.Command(0, est.command, "full", recs[0]),
              ev.Capture(1, img), ev.Estimated(1, img, est, img), _iteration(1, "converged", est, record=recs[1]),
              ev.Result({"status": "converged"})]:
        log.handle(e)
    assert Demonstration.load(tmp_path / "demo").gripper_width_mm == 12.0
    lines = (tmp_path / "iterations.jsonl").read_text().splitlines()
    assert lines == [json.dumps(r) for r in recs]  # the records as they were sent, one line each
    for r in recs:
        assert (tmp_path / r["image"]).is_file() and (tmp_path / r["matches_figure"]).is_file()
    assert figure_path("images", 3) == "images/iter_003.png"


def test_a_failing_sink_stops_the_run_and_a_failing_observer_does_not():
    class Full:
        def handle(self, event):
            raise OSError("no space left on device")

    class Seen:
        def __init__(self):
            self.events = []

        def handle(self, event):
            self.events.append(event)

    warned: list[str] = []
    seen = Seen()
    stream = ev.Stream([seen], ev.Observers([Full(), seen], warn=warned.append))
    stream.emit(ev.Capture(0, None))
    assert len(seen.events) == 2 and len(warned) == 1  # sink first, then the observers; one warning
    with pytest.raises(OSError, match="no space"):
        ev.Stream([Full()], ev.Observers([seen])).emit(ev.Capture(1, None))
    assert len(seen.events) == 2  # the observers get nothing the run log could not write
