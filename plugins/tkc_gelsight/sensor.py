"""The GelSight Mini through OpenCV/V4L2: discovery, MJPG 3280x2464, vendor crop, reader thread."""
from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import cv2

from tkc.errors import ConfigError, HardwareError
from tkc.interfaces import Sensor
from tkc.types import Image

from tkc_gelsight import discovery
from tkc_gelsight.frames import OUTPUT_SIZE, VENDOR_CROP, check_crop, check_size, process_frame
from tkc_gelsight.reader import FrameReader

log = logging.getLogger(__name__)


def load_gel_calibration(path: str, output_size: tuple[int, int], context: Any = None) -> Any:
    """The gel calibration ``path`` checked against this sensor (its image size, and the sensor
    calibration's mm per pixel within 2 %), offered to the run in ``context.shared``
    (:data:`tkc.shape.SHARED_CALIBRATION`).

    Raises:
        InputError: missing or corrupt file; ConfigError: made for other images or another scale.
    """
    from tkc.shape import SHARED_CALIBRATION, Calibration

    cal = Calibration.load(path)
    if tuple(cal.image_size) != tuple(output_size):
        raise ConfigError(f"sensor.calibration_file {path!r} was made on {cal.image_size[0]}x{cal.image_size[1]} images "
                          f"but this sensor delivers {output_size[0]}x{output_size[1]} (sensor.output_size); calibrate "
                          f"the gel at this resolution with 'tkc shape calibrate'")
    geometry = getattr(context, "calibration", None)
    mm = getattr(geometry, "mm_per_px", None)
    if mm is not None and any(abs(a - b) > 0.02 * b for a, b in zip(cal.mm_per_px, mm)):
        raise ConfigError(f"sensor.calibration_file {path!r} was made at {cal.mm_per_px[0]:g} x {cal.mm_per_px[1]:g} mm "
                          f"per pixel but sensor.calibration.mm_per_px is {mm[0]:g} x {mm[1]:g}; recalibrate the gel "
                          f"with 'tkc shape calibrate --mm-per-px {mm[0]:g}' or correct sensor.calibration")
    if context is not None:
        context.shared[SHARED_CALIBRATION] = lambda: cal
    return cal


def _is_camera_node(path: str) -> bool:
    try:
        import stat

        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


class GelSightMini(Sensor):
    """A GelSight Mini read through OpenCV.

    Args:
        device: ``None`` (find by ``name``/``serial``), a V4L2 index (``2``), or a path
            (``/dev/video2``, a ``/dev/v4l/by-id/...`` link, or a video file for tests and replay).
        name: camera name to look for (``/sys/class/video4linux/*/name``, ``/dev/v4l/by-id``).
        serial: serial to choose among several sensors (e.g. "28DJ-3ENE").
        width, height: requested stream size in pixels (the Mini's only mode is 3280x2464).
        fourcc: requested stream codec ("MJPG").
        crop: border fraction cropped from each side (vendor 0.15).
        output_size: ``[height, width]`` of the delivered image (240x320).
        warmup_frames: frames discarded after opening.
        frame_timeout_s: seconds without a new (changed) frame before the camera counts as
            frozen or unplugged.
        open_timeout_s: seconds allowed for the first frame after opening (warm-up included).
        fresh_frames: new frames to wait for in ``capture()`` so the image postdates the call.
        reconnect: reopen the camera once when it stops delivering before failing.
        sys_root, by_id_root, dev_root: where discovery looks (tests point them at a fake tree).
        calibration_file: a gel calibration (``tkc shape calibrate``): every frame of a run is then
            reconstructed with it (press depth, contact area, tilt: docs/shape.md) and
            ``descriptor=shape`` uses it; checked here, before anything connects (a missing,
            corrupt or mismatched file is one sentence).
    """

    profile = "gelsight_mini"  # the geometry it delivers by default (tkc.profiles; sensor.profile=... overrides)

    is_hardware = True

    def __init__(
        self,
        device: int | str | None = None,
        name: str = discovery.DEFAULT_NAME,
        serial: str | None = None,
        width: int = 3280,
        height: int = 2464,
        fourcc: str = "MJPG",
        crop: float = VENDOR_CROP,
        output_size: Any = OUTPUT_SIZE,
        warmup_frames: int = 15,
        frame_timeout_s: float = 2.0,
        open_timeout_s: float = 8.0,
        fresh_frames: int = 1,
        reconnect: bool = True,
        sys_root: str = discovery.SYS_ROOT,
        by_id_root: str = discovery.BY_ID_ROOT,
        dev_root: str = discovery.DEV_ROOT,
        calibration_file: str | None = None,
        context: Any = None,
    ) -> None:
        self.device = device
        self.camera_name = name
        self.serial = None if serial in (None, "") else str(serial)
        self.width, self.height = int(width), int(height)
        if len(str(fourcc)) != 4:
            raise ConfigError(f"sensor fourcc must be 4 characters like 'MJPG', got {fourcc!r}")
        self.fourcc = str(fourcc)
        self.crop = check_crop(crop)
        self.output_size = check_size(output_size)
        self.warmup_frames = int(warmup_frames)
        self.frame_timeout_s = float(frame_timeout_s)
        self.open_timeout_s = float(open_timeout_s)
        self.fresh_frames = max(0, int(fresh_frames))
        self.reconnect = bool(reconnect)
        self.roots = {"sys_root": sys_root, "by_id_root": by_id_root, "dev_root": dev_root}
        self._reader: FrameReader | None = None
        self._source: str | int | None = None
        self.last_timestamp: float = 0.0
        self.reconnects = 0
        self.shape_calibration = None
        if calibration_file not in (None, ""):
            self.shape_calibration = load_gel_calibration(str(calibration_file), self.output_size, context)

    # -- opening -----------------------------------------------------------------------------
    def resolve(self) -> str | int:
        """The index or path OpenCV will open (runs discovery when ``device`` is None)."""
        dev = self.device
        if dev is None or (isinstance(dev, str) and dev.strip() == ""):
            found = discovery.find_device(self.camera_name, self.serial, **self.roots)
            log.info("found %s at %s (%s)", self.camera_name, found.path, found.source)
            return found.path
        if isinstance(dev, int) or (isinstance(dev, str) and dev.strip().isdigit()):
            return int(dev)
        p = Path(str(dev)).expanduser()
        if not p.exists():
            raise HardwareError(
                f"sensor device {str(p)!r} does not exist; plug the sensor in, or leave sensor.device "
                f"unset to find it by name ({self.camera_name!r})"
            )
        return str(p.resolve())

    def _open_capture(self, source: str | int) -> cv2.VideoCapture:
        is_node = isinstance(source, int) or _is_camera_node(source)
        cap = cv2.VideoCapture(source, cv2.CAP_V4L2) if is_node else cv2.VideoCapture(source)
        if not cap.isOpened():
            cap.release()
            raise HardwareError(
                f"OpenCV could not open the sensor at {source!r}; check that no other program uses "
                f"it and that you may read it (add yourself to the 'video' group)"
            )
        if is_node:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*self.fourcc))
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
            got = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            if got != (self.width, self.height):
                log.warning("sensor streams %dx%d, not the requested %dx%d", *got, self.width, self.height)
        return cap

    def _start_reader(self) -> None:
        assert self._source is not None
        cap = self._open_capture(self._source)
        pace = 0.0
        if not (isinstance(self._source, int) or _is_camera_node(self._source)):
            fps = cap.get(cv2.CAP_PROP_FPS) or 25.0  # a file plays at its own rate, like a live camera
            pace = 1.0 / fps if 0 < fps < 1000 else 1.0 / 25.0
        self._reader = FrameReader(
            cap, lambda f: process_frame(f, self.crop, self.output_size), self.warmup_frames, pace
        ).start()
        if self._reader.wait_newer(0, self.open_timeout_s) is None:
            self._reader.stop()
            self._reader = None
            raise HardwareError(
                f"the sensor at {self._source!r} opened but delivered no image within "
                f"{self.open_timeout_s:g} s; unplug and replug it, then rerun"
            )

    def connect(self) -> None:
        if self._reader is not None:
            return
        self._source = self.resolve()
        self._start_reader()

    def disconnect(self) -> None:
        if self._reader is not None:
            self._reader.stop()
            self._reader = None

    @property
    def is_connected(self) -> bool:
        return self._reader is not None

    # -- frames ------------------------------------------------------------------------------
    def latest(self) -> tuple[Image, float]:
        """The newest frame and its wall-clock timestamp (s) without waiting."""
        self.connect()
        assert self._reader is not None
        img, stamp, _ = self._reader.latest()
        assert img is not None  # connect() waited for one
        return img, stamp

    def capture(self) -> Image:
        """A frame newer than this call (``fresh_frames`` new frames), uint8 ``[240, 320, 3]`` RGB.

        Raises:
            HardwareError: no new frame within ``frame_timeout_s`` even after one reconnect.
        """
        self.connect()
        assert self._reader is not None
        seq = self._reader.seq
        got = self._reader.wait_newer(seq + self.fresh_frames - 1, self.frame_timeout_s) if self.fresh_frames else None
        if self.fresh_frames == 0:
            img, stamp, _ = self._reader.latest()
            got = (img, stamp, 0) if img is not None else None
        if got is None and self.reconnect:
            log.warning(
                "sensor %r gave no new frame for %.1f s; reconnecting once", self._source, self.frame_timeout_s
            )
            self._reader.stop()
            self._reader = None
            self.reconnects += 1
            try:
                if self.device is None:  # found by name: a replugged sensor may have a new /dev/videoN
                    self._source = self.resolve()
                self._start_reader()
            except HardwareError:
                got = None
            else:
                assert self._reader is not None
                got = self._reader.wait_newer(0, self.frame_timeout_s)
        if got is None:
            raise HardwareError(
                f"the sensor at {self._source!r} is frozen or unplugged (no new frame for "
                f"{self.frame_timeout_s:g} s{' after reconnecting' if self.reconnect else ''}); check the USB "
                f"cable, unplug and replug the sensor, then rerun"
            )
        img, stamp, _ = got
        self.last_timestamp = stamp
        return img


class Digit(GelSightMini):
    """A DIGIT (GelSight Inc. / Meta) read through OpenCV: the same reader as the Mini, with the
    DIGIT's defaults. It is a UVC camera named ``DIGIT`` (``/dev/v4l/by-id/usb-...DIGIT_<serial>-video-index0``),
    streaming 320x240 at 60 fps (or 640x480 at 30: ``width=640 height=480``); nothing is cropped and
    the delivered image is 240x320 (``sensor.profile=digit``: 0.04 mm per pixel). Options as
    :class:`GelSightMini`; ``serial`` is the DIGIT's (e.g. ``D20001``)."""

    profile = "digit"  # the geometry it delivers by default (tkc.profiles; sensor.profile=... overrides)

    def __init__(self, device: int | str | None = None, name: str = "DIGIT", serial: str | None = None,
                 width: int = 320, height: int = 240, fourcc: str = "MJPG", crop: float = 0.0,
                 output_size: Any = OUTPUT_SIZE, warmup_frames: int = 15, frame_timeout_s: float = 2.0,
                 open_timeout_s: float = 8.0, fresh_frames: int = 1, reconnect: bool = True,
                 sys_root: str = discovery.SYS_ROOT, by_id_root: str = discovery.BY_ID_ROOT,
                 dev_root: str = discovery.DEV_ROOT, calibration_file: str | None = None, context: Any = None) -> None:
        super().__init__(device, name, serial, width, height, fourcc, crop, output_size, warmup_frames,
                         frame_timeout_s, open_timeout_s, fresh_frames, reconnect, sys_root, by_id_root, dev_root,
                         calibration_file, context)
