"""FrameReader with a fake clock, stepped synchronously (no thread, no real waiting)."""
from __future__ import annotations

import threading
import time

import numpy as np

from tkc_gelsight.reader import FrameReader


class FakeClock:
    """Time advances only when the reader sleeps or waits."""

    def __init__(self) -> None:
        self.t = 100.0

    def monotonic(self) -> float:
        return self.t

    def time(self) -> float:
        return 1.7e9 + self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds

    def wait(self, waitable: threading.Condition | threading.Event, seconds: float) -> None:
        self.t += seconds


class FakeCapture:
    """``read()`` serves the given frames in order (None = a failed read), then fails."""

    def __init__(self, frames: list[np.ndarray | None]) -> None:
        self.frames = list(frames)
        self.released = False

    def read(self):
        f = self.frames.pop(0) if self.frames else None
        return (f is not None), f

    def release(self) -> None:
        self.released = True


def frame(i: int) -> np.ndarray:
    return np.full((2, 2, 3), i, np.uint8)


def reader(frames, **kw) -> tuple[FrameReader, FakeClock]:
    clock = FakeClock()
    return FrameReader(FakeCapture(frames), lambda f: f, clock=clock, **kw), clock


def test_warmup_frames_are_dropped_and_the_newest_frame_wins():
    r, _ = reader([frame(i) for i in range(10)], warmup_frames=3)
    published = [r.read_once() for _ in range(10)]
    assert published == [False] * 3 + [True] * 7
    img, _, seq = r.latest()
    assert int(img[0, 0, 0]) == 9 and seq == 7 and r.frames_read == 10


def test_a_repeated_frame_is_not_new():
    r, _ = reader([frame(1), frame(1), frame(1), frame(2)])
    assert [r.read_once() for _ in range(4)] == [True, False, False, True]
    assert r.seq == 2


def test_a_failed_read_is_counted_and_backs_off():
    r, clock = reader([None, frame(1)])
    t0 = clock.t
    assert r.read_once() is False and r.read_failures == 1
    assert abs(clock.t - t0 - 0.005) < 1e-9
    assert r.read_once() is True


def test_a_file_is_read_at_its_frame_rate():
    r, clock = reader([frame(i) for i in range(5)], pace_s=0.04)
    stamps = []
    for _ in range(5):
        r.read_once()
        stamps.append(r.latest()[1])
    assert np.allclose(np.diff(stamps), 0.04)


def test_wait_newer_times_out_in_fake_time():
    r, clock = reader([])
    t0, real0 = clock.t, time.monotonic()
    assert r.wait_newer(0, timeout_s=2.0) is None
    assert clock.t - t0 >= 2.0 and time.monotonic() - real0 < 0.5


def test_wait_newer_returns_a_newer_frame_at_once():
    r, clock = reader([frame(1), frame(2)])
    r.read_once()
    r.read_once()
    t0 = clock.t
    img, stamp, seq = r.wait_newer(1, timeout_s=2.0)
    assert seq == 2 and int(img[0, 0, 0]) == 2 and stamp == 1.7e9 + t0 and clock.t == t0
