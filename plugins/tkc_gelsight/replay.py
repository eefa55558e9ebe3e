"""Replay a folder of images, a video file or a ROS 2 bag's image topic as a sensor, through the
same crop and resize."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tkc.errors import ConfigError, InputError
from tkc.interfaces import Sensor
from tkc.types import Image

from tkc_gelsight.frames import OUTPUT_SIZE, VENDOR_CROP, check_crop, check_size, process_frame

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class ReplaySensor(Sensor):
    """Plays recorded frames; each ``capture()`` returns the next one.

    Args:
        source: a folder of images (sorted by name), a video file, or a rosbag2 bag (a bag folder,
            ``.mcap`` or ``.db3``; needs ``pip install '.[ros]'``, docs/ros.md).
        path: the same as ``source`` (``sensor.path=BAG``); give one of the two.
        topic: the bag's image topic (sensor_msgs/msg/Image or CompressedImage); ``None`` = its
            only image topic.
        loop: start again at the end; otherwise the end raises InputError.
        crop: border fraction cropped from each side; ``None`` = the vendor 0.15 for frames
            larger than ``output_size`` (raw camera frames), 0 for frames already at that size.
        output_size: ``[height, width]`` of the delivered image; it must be the calibration's
            ``image_size``. A frame of another geometry (smaller, or another aspect ratio after the
            crop) is refused in one sentence, never resized to it.
    """

    profile = "gelsight_mini"  # the geometry it delivers by default (tkc.profiles; sensor.profile=... overrides)

    def __init__(self, source: str | None = None, loop: bool = True, crop: float | None = None,
                 output_size: Any = OUTPUT_SIZE, path: str | None = None, topic: str | None = None,
                 context: Any = None) -> None:
        if source and path and str(source) != str(path):
            raise InputError(f"give the replay sensor one of sensor.source and sensor.path, not both ({source!r}, {path!r})")
        source = source or path
        if not source:
            raise InputError("the replay sensor needs sensor.source=FOLDER_OR_VIDEO (or sensor.path=BAG for a ROS 2 bag)")
        self.source = Path(str(source)).expanduser()
        self.topic = str(topic) if topic else None
        self._bag: Any = None
        self._bag_frames: Any = None
        self.loop = bool(loop)
        self.crop = None if crop is None else check_crop(crop)
        self.output_size = check_size(output_size)
        calib = getattr(context, "calibration", None)
        if calib is not None and tuple(calib.image_size) != self.output_size:  # frames of one geometry, read at another
            ch, cw = calib.image_size
            raise ConfigError(
                f"the replay sensor delivers {self.output_size[1]}x{self.output_size[0]} px images (sensor.output_size="
                f"[{self.output_size[0]}, {self.output_size[1]}]) but the calibration is of {cw}x{ch} px images "
                f"(sensor.profile, sensor.calibration.image_size); set sensor.output_size=[{ch}, {cw}] or the calibration "
                f"of the recorded sensor")
        self._files: list[Path] | None = None
        self._cap: cv2.VideoCapture | None = None
        self._index = 0
        self.frames_delivered = 0

    def connect(self) -> None:
        if self.is_connected:
            return
        from tkc_gelsight.bag import is_bag

        if self.source.exists() and is_bag(self.source):
            self._open_bag()
        elif self.topic:
            raise InputError(f"sensor.topic is set but {str(self.source)!r} is not a ROS 2 bag (a rosbag2 folder, "
                             f".mcap or .db3 file)" + ("" if self.source.exists() else "; it does not exist"))
        elif self.source.is_dir():
            files = sorted(p for p in self.source.iterdir() if p.suffix.lower() in IMAGE_EXTS)
            if not files:
                raise InputError(f"replay folder {str(self.source)!r} holds no images ({', '.join(IMAGE_EXTS)})")
            self._files = files
        elif self.source.is_file():
            self._cap = self._open_video()
        else:
            raise InputError(f"replay source {str(self.source)!r} does not exist; give a folder of images, a video file or a ROS 2 bag")

    def _open_video(self) -> cv2.VideoCapture:
        cap = cv2.VideoCapture(str(self.source))
        if not cap.isOpened():
            raise InputError(f"replay source {str(self.source)!r} is not a video OpenCV can read")
        return cap

    def _open_bag(self) -> None:
        from tkc_gelsight.bag import BagImages

        self._bag = BagImages(self.source, self.topic)
        self._bag_frames = self._bag.frames()

    def _next_bag_frame(self) -> np.ndarray:
        from tkc_gelsight.bag import check_geometry

        for _ in range(2):
            nxt = next(self._bag_frames, None)
            if nxt is not None:
                i, _, bgr = nxt
                check_geometry(bgr.shape, self.output_size, self.crop,
                               f"message {i} of topic {self._bag.topic!r} in bag {str(self.source)!r}")
                return bgr
            if not self.loop or self.frames_delivered == 0:
                self._end()
            self._bag_frames = self._bag.frames()  # from the first message again
        self._end()
        raise AssertionError  # unreachable

    @property
    def bag_messages(self) -> int | None:
        """The number of images on the bag's topic (connected to a bag), else None."""
        return None if self._bag is None else int(self._bag.count)

    @property
    def bag_topic(self) -> str | None:
        """The topic replayed (connected to a bag), else None."""
        return None if self._bag is None else str(self._bag.topic)

    def disconnect(self) -> None:
        if self._bag is not None:
            self._bag.close()
        self._bag = self._bag_frames = None
        if self._cap is not None:
            self._cap.release()
        self._cap = None
        self._files = None
        self._index = 0

    @property
    def is_connected(self) -> bool:
        return self._files is not None or self._cap is not None or self._bag is not None

    def _process(self, bgr: np.ndarray, where: str | None = None) -> Image:
        """Crop and resize a frame of the delivered geometry (or a larger one of its aspect ratio);
        another geometry is refused, never resized to it (``where`` names the frame)."""
        if where is not None:
            from tkc.images import check_image_size
            from tkc_gelsight.bag import check_geometry

            check_image_size(bgr.shape, where)
            check_geometry(bgr.shape, self.output_size, self.crop, where)
        crop = self.crop
        if crop is None:
            crop = VENDOR_CROP if bgr.shape[0] > self.output_size[0] else 0.0
        return process_frame(bgr, crop, self.output_size)

    def _end(self) -> None:
        raise InputError(f"replay source {str(self.source)!r} has no more frames (set sensor.loop=true to repeat it)")

    def capture(self) -> Image:
        self.connect()
        if self._bag is not None:
            bgr = self._next_bag_frame()
        elif self._files is not None:
            if self._index >= len(self._files):
                if not self.loop:
                    self._end()
                self._index = 0
            path = self._files[self._index]
            self._index += 1
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError(f"replay image {str(path)!r} could not be read; remove it or convert it to PNG")
            where = f"replay image {str(path)!r}"
        else:
            assert self._cap is not None
            ok, bgr = self._cap.read()
            if not ok:
                if not self.loop or self.frames_delivered == 0:
                    self._end()
                self._cap.release()
                self._cap = self._open_video()
                ok, bgr = self._cap.read()
                if not ok:
                    self._end()
            where = f"frame {self.frames_delivered} of replay video {str(self.source)!r}"
        self.frames_delivered += 1
        return self._process(bgr, None if self._bag is not None else where)
