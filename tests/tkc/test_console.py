"""tkc.console: the console reporter's line for each iteration of a fake event stream."""
from __future__ import annotations

import numpy as np

from tkc import events as ev
from tkc.console import ConsoleObserver, iteration_line
from tkc.types import Estimate, Pose2D
from events_testing import fake_estimate, fake_iteration


_estimate, _iteration = fake_estimate, fake_iteration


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


def test_a_converged_estimate_with_theta_free_says_so_and_why():
    e = Estimate.of(Pose2D(0.01, 0.0, 0.0).inverse(), "full", matches=_estimate().matches, residual_mm=0.01,
                    reason="the contact is symmetric under rotation", theta_free=True)
    assert iteration_line(_iteration(0, "converged", e)).endswith(
        " -> converged in x, z; theta free (the contact is symmetric under rotation)")


def test_contact_text_holds_the_gels_numbers_or_nothing():
    from tkc.console import contact_text

    rec = {"press_depth_mm": 0.5123, "contact_area_mm2": 245.4, "tilt_x_deg": 0.31, "tilt_z_deg": -0.5}
    assert contact_text(rec) == " | press 0.512 mm, area 245 mm^2, tilt x +0.3 z -0.5 deg"
    assert contact_text({"press_depth_mm": 0.5}) == ""
    assert contact_text({**rec, "tilt_z_deg": None}) == ""
    line = iteration_line(_iteration(0, "shift", _estimate(), record=rec))
    assert " | press 0.512 mm, area 245 mm^2, tilt x +0.3 z -0.5 deg -> release, shift, re-grasp" in line


def test_the_console_echoes_a_notice():
    lines: list[str] = []
    ConsoleObserver(echo=lines.append).handle(ev.Notice("no ground truth: sensor=replay does not observe it"))
    assert lines == ["no ground truth: sensor=replay does not observe it"]
