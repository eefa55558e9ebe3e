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
