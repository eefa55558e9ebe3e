"""Observers for the event tests, given to a run as ``viz.observers=[events_testing:Recorder]``."""
from __future__ import annotations

from typing import Any


class Recorder:
    """Keeps every event it receives (class-level, so a test can read what a run sent)."""

    events: list[Any] = []
    closed = 0

    def __init__(self, label: str = "") -> None:
        self.label = label

    def handle(self, event: Any) -> None:
        Recorder.events.append(event)

    def close(self) -> None:
        Recorder.closed += 1


class Broken:
    """Raises on every event and on close."""

    calls = 0

    def handle(self, event: Any) -> None:
        Broken.calls += 1
        raise RuntimeError("viewer went away")

    def close(self) -> None:
        raise RuntimeError("cannot flush")


def fake_estimate(x=1.0, z=-0.5, th=0.0, kind="full", reason=""):
    """An estimate of the motion ``(x, z, th)`` (mm, deg) with two matches, as a pipeline returns it."""
    import numpy as np

    from tkc.types import Estimate, Matches, Pose2D

    m = Matches(goal_uv=np.array([[10.0, 20.0], [30.0, 40.0]]), current_uv=np.array([[12.0, 21.0], [33.0, 41.0]]),
                scores=np.array([0.931, 0.9]))
    return Estimate.of(Pose2D(x, z, th).inverse(), kind, matches=m, residual_mm=0.01, reason=reason)


def fake_iteration(i, outcome, est, truth=None, record=None, reason=None):
    """The loop's ``Iteration`` event of iteration ``i`` (its record minimal unless given)."""
    from tkc import events as ev

    from tkc.records import IterationRecord, Outcome

    rec = dict(record or {"iteration": i, "action": Outcome(outcome).action.value})
    if truth is not None:
        rec.setdefault("estimate_error_mm", 0.1234)
    return ev.Iteration(i, est, IterationRecord.from_json(rec), outcome, truth, est.kind, reason)
