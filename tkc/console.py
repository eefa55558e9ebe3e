"""The console reporter of a run: one line per loop iteration, from the loop's events.

    iter 0: dP = (+1.234 mm, -0.567 mm, +0.00 deg) |dP| = 1.358 mm scores [0.93 0.91] -> release, shift, re-grasp
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from tkc import events as ev
from tkc.records import Outcome

#: what follows ``->`` for each outcome of a shift, by the estimate's kind
SHIFTS = {"ambiguous": "step along the constrained directions only (ambiguous)",
          "cautious": "damped step toward the least-motion explanation (ambiguous between separate poses)",
          "partial": "partial (translation-only) step"}


def contact_text(record: Any) -> str:
    """`` | press 0.512 mm, area 245 mm^2, tilt x +0.3 z -0.5 deg`` when the record holds the
    gel's numbers (:mod:`tkc.shape.contact_stats`), else ""."""
    try:  # an IterationRecord, or the mapping of a summary's demo_contact
        return (f" | press {record.get('press_depth_mm'):.3f} mm, area {record.get('contact_area_mm2'):.0f} mm^2, "
                f"tilt x {record.get('tilt_x_deg'):+.1f} z {record.get('tilt_z_deg'):+.1f} deg")
    except (AttributeError, TypeError, ValueError):
        return ""


def iteration_line(e: ev.Iteration) -> str:
    """The console line of one iteration: dP, the scores, the true dP and the error (simulator
    only), and what the loop did."""
    d, truth = e.estimate.displacement, e.truth
    line = (f"iter {e.iteration}: dP = ({d.x_mm:+.3f} mm, {d.z_mm:+.3f} mm, {d.theta_deg:+.2f} deg) "
            f"|dP| = {d.norm_mm:.3f} mm scores {np.array2string(e.estimate.matches.scores, precision=2)}")
    if truth is not None:
        line += (f" | true ({truth.x_mm:+.3f}, {truth.z_mm:+.3f}, {truth.theta_deg:+.2f}) "
                 f"err {e.record.estimate_error_mm:.3f} mm")
    line += contact_text(e.record)
    if e.outcome == Outcome.CONVERGED:
        return line + (" -> converged in x, z; theta free (" + e.estimate.reason + ")" if e.estimate.theta_free else " -> converged")
    if e.outcome == Outcome.BOUND:
        return line + " -> refused (bound)"
    if e.outcome in (Outcome.AMBIGUOUS, Outcome.REFUSED):
        return line + f" -> {e.outcome} ({e.reason})"
    why = e.estimate.reason
    if e.step == "partial" and why:  # says why: part of the contact out of view, or too few pairs
        return line + f" -> partial step ({why})"
    contact = e.estimate.contact
    if e.step == "ambiguous" and contact is not None and contact.cautious_pose is not None:
        return line + " -> " + SHIFTS["cautious"]
    return line + " -> " + SHIFTS.get(e.step, "release, shift, re-grasp")


class ConsoleObserver(ev.Observer):
    """Prints :func:`iteration_line` for every :class:`~tkc.events.Iteration`, and each
    :class:`~tkc.events.Notice` (e.g. why a run has no ground truth), through ``echo``."""

    name = "console"

    def __init__(self, echo: Callable[[str], Any] = print) -> None:
        self.echo = echo

    def on_iteration(self, e: ev.Iteration) -> None:
        self.echo(iteration_line(e))

    def on_notice(self, e: ev.Notice) -> None:
        self.echo(e.message)
