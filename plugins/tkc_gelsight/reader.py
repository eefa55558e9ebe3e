"""A background thread that reads a cv2.VideoCapture continuously and keeps only the newest frame.

Reading synchronously at the caller's pace acts on stale buffered frames (the Mini streams
15-25 fps; a loop that reads once per re-grasp would get an image seconds old). The thread
drains the stream, processes each frame, and publishes the newest with its timestamp and a
sequence number. A frame byte-identical to the previous one is not counted as new, so a
frozen camera looks like one that stopped delivering.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Callable

import numpy as np

from tkc.types import Image

log = logging.getLogger(__name__)


class Clock:
    """The reader's time source: monotonic seconds, wall-clock stamps and waits (tests pass a fake)."""

    monotonic = staticmethod(time.monotonic)
    time = staticmethod(time.time)

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)

    def wait(self, waitable: threading.Condition | threading.Event, seconds: float) -> None:
        """Wait on a held condition (or an event) for at most ``seconds``."""
        waitable.wait(seconds)


class FrameReader:
    """Reads ``capture`` in a daemon thread; ``wait_newer`` serves the newest processed frame.

    Args:
        capture: an opened ``cv2.VideoCapture`` (anything with ``read()`` and ``release()``).
        process: BGR frame -> delivered RGB image.
        warmup_frames: frames to discard after opening (first frames are dark or dim).
        pace_s: least seconds between reads; a file played as a live camera is read at its
            frame rate (a camera paces itself: 0).
        clock: time source (:class:`Clock`); a test passes a fake one and calls :meth:`read_once`
            instead of starting the thread.
    """

    def __init__(
        self, capture: object, process: Callable[[np.ndarray], Image], warmup_frames: int = 0, pace_s: float = 0.0,
        clock: Clock | None = None,
    ) -> None:
        self._clock = clock or Clock()
        self._prev: Image | None = None
        self._next_read: float | None = None
        self._cap = capture
        self._process = process
        self._warmup = max(0, int(warmup_frames))
        self._pace_s = max(0.0, float(pace_s))
        self._cond = threading.Condition()
        self._frame: Image | None = None
        self._stamp = 0.0
        self._seq = 0
        self._stop = threading.Event()
        self.read_failures = 0
        self.frames_read = 0
        self._thread = threading.Thread(target=self._run, name="tkc-gelsight-reader", daemon=True)

    def start(self) -> "FrameReader":
        self._thread.start()
        return self

    @property
    def seq(self) -> int:
        """Number of distinct frames published so far."""
        with self._cond:
            return self._seq

    def latest(self) -> tuple[Image | None, float, int]:
        """``(image, timestamp_s, seq)`` of the newest frame without waiting (image None if none yet)."""
        with self._cond:
            return self._frame, self._stamp, self._seq

    def wait_newer(self, seq: int, timeout_s: float) -> tuple[Image, float, int] | None:
        """Wait until a frame with sequence number > ``seq`` exists; None after ``timeout_s``."""
        deadline = self._clock.monotonic() + timeout_s
        with self._cond:
            while self._seq <= seq:
                left = deadline - self._clock.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._clock.wait(self._cond, min(left, 0.1))
            assert self._frame is not None
            return self._frame, self._stamp, self._seq

    def _run(self) -> None:
        while not self._stop.is_set():
            self.read_once()

    def read_once(self) -> bool:
        """One read of the capture (paced by ``pace_s``); True if it published a new frame. The
        thread calls it in a loop; a test with a fake clock calls it directly."""
        clock = self._clock
        if self._pace_s:
            if self._next_read is None:
                self._next_read = clock.monotonic()
            wait = self._next_read - clock.monotonic()
            if wait > 0:
                clock.wait(self._stop, wait)
            self._next_read = max(self._next_read + self._pace_s, clock.monotonic())
        try:
            ok, frame = self._cap.read()  # type: ignore[attr-defined]
        except Exception as e:  # a driver error must not kill the thread silently
            log.warning("camera read raised %s", e)
            ok, frame = False, None
        if not ok or frame is None or frame.size == 0:
            self.read_failures += 1
            clock.sleep(0.005)
            return False
        self.frames_read += 1
        if self._warmup > 0:
            self._warmup -= 1
            return False
        img = self._process(frame)
        stamp = clock.time()
        if self._prev is not None and np.array_equal(img, self._prev):
            return False  # a frozen camera repeats its last frame
        self._prev = img
        with self._cond:
            self._frame, self._stamp = img, stamp
            self._seq += 1
            self._cond.notify_all()
        return True

    def stop(self, join_timeout_s: float = 1.0) -> None:
        """Stop the thread and release the capture (a read blocked in the driver is abandoned)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(join_timeout_s)
        if not self._thread.is_alive():
            try:
                self._cap.release()  # type: ignore[attr-defined]
            except Exception:  # pragma: no cover - release of a dead device
                pass
        else:  # blocked in read(): release from here could crash the driver; let it die with the process
            log.warning("camera reader thread is blocked in the driver; abandoning it")
