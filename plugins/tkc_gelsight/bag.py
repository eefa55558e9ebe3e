"""Reading an image topic of a rosbag2 bag (MCAP or SQLite3 storage) with ``rosbags``.

A bag is a rosbag2 folder (``metadata.yaml`` and its storage files) or one storage file
(``.mcap``, ``.db3``). Every failure is one sentence (:class:`tkc.errors.InputError`): no such
topic (the topics are listed), a topic of another message type, a truncated or corrupt bag, an
image encoding tkc does not read.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np

from tkc.errors import InputError
from tkc.rosbag import IMAGE, require_rosbags, typestore

STORAGE_SUFFIXES = (".mcap", ".db3")
COMPRESSED = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = (IMAGE, COMPRESSED)
#: raw encodings read (8-bit); rgba8/bgra8 drop alpha
ENCODINGS = ("rgb8", "bgr8", "mono8", "rgba8", "bgra8")


def to_bgr(msg: Any, msgtype: str, where: str) -> np.ndarray:
    """A sensor_msgs Image or CompressedImage as an ``[H, W, 3]`` uint8 BGR frame (OpenCV's order).

    Raises:
        InputError: an encoding tkc does not read, a data size that does not match the header,
            or compressed data OpenCV cannot decode; ``where`` names the message.
    """
    if msgtype == COMPRESSED:
        buf = np.frombuffer(bytes(msg.data), np.uint8)
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
        if img is None:
            raise InputError(f"{where}: the CompressedImage (format {msg.format!r}) could not be decoded by OpenCV; "
                             f"record jpeg or png images")
        return img
    enc = str(msg.encoding).lower()
    if enc not in ENCODINGS:
        raise InputError(f"{where}: image encoding {msg.encoding!r} is not read by tkc; record "
                         f"{', '.join(ENCODINGS[:3])} (8 bits per channel) or a jpeg/png CompressedImage")
    ch = {"mono8": 1, "rgb8": 3, "bgr8": 3}.get(enc, 4)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), np.uint8)
    if h <= 0 or w <= 0 or step < w * ch or data.size < h * step:
        raise InputError(f"{where}: the image header says {w}x{h} px {enc} (step {step}) but it holds {data.size} "
                         f"bytes; the message is corrupt")
    img = data[: h * step].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if enc == "mono8":
        return cv2.cvtColor(np.ascontiguousarray(img[..., 0]), cv2.COLOR_GRAY2BGR)
    if enc in ("rgb8", "rgba8"):
        return np.ascontiguousarray(img[..., 2::-1])
    return np.ascontiguousarray(img[..., :3])




def is_bag(path: str | Path) -> bool:
    """A rosbag2 folder (holding ``metadata.yaml`` or a storage file) or a ``.mcap`` / ``.db3`` file."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file() or any(f.suffix in STORAGE_SUFFIXES for f in p.iterdir())
    return p.suffix.lower() in STORAGE_SUFFIXES


def _storage(p: Path) -> Path:
    """What rosbags opens: the folder when it has metadata.yaml, else its only storage file."""
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        files = sorted(f for f in p.iterdir() if f.suffix in STORAGE_SUFFIXES)
        if len(files) != 1:
            raise InputError(f"bag folder {str(p)!r} has no metadata.yaml and {len(files)} storage files; give one "
                             f".mcap or .db3 file as sensor.path")
        return files[0]
    return p


def corrupt(path: Path, e: BaseException, at: str = "") -> InputError:
    """The sentence of a bag rosbags cannot read."""
    why = (str(e).strip().splitlines() or [type(e).__name__])[0].rstrip(".")
    mcap = path.suffix == ".mcap" or (path.is_dir() and any(f.suffix == ".mcap" for f in path.iterdir()))
    fix = "; re-record it" + (" or repair it with the mcap CLI: mcap recover IN.mcap -o OUT.mcap" if mcap else "")
    return InputError(f"bag {str(path)!r} is truncated or corrupt{at} ({why}){fix}")


def describe_topics(topics: dict[str, tuple[str, int]]) -> str:
    return ", ".join(f"{t} ({typ}, {n} messages)" for t, (typ, n) in sorted(topics.items())) or "none"


class BagImages:
    """The images of one topic of a bag, in recording order, as BGR frames (OpenCV's order).

    Args:
        path: a rosbag2 folder or a ``.mcap`` / ``.db3`` file.
        topic: the image topic; ``None`` = the bag's only image topic.
    """

    def __init__(self, path: str | Path, topic: str | None = None) -> None:
        require_rosbags()
        from rosbags.highlevel import AnyReader

        self.path = Path(path)
        try:
            self._reader = AnyReader([_storage(self.path)], default_typestore=typestore())
            self._reader.open()
        except InputError:
            raise
        except Exception as e:  # AnyReaderError, a storage error, a short read of the header ...
            raise corrupt(self.path, e) from None
        try:
            self.topic, self.msgtype = self._select(topic)
        except BaseException:
            self.close()
            raise
        self._conns = [c for c in self._reader.connections if c.topic == self.topic]
        self.count = sum(c.msgcount for c in self._conns)

    def topics(self) -> dict[str, tuple[str, int]]:
        """topic -> (message type, message count)."""
        out: dict[str, tuple[str, int]] = {}
        for c in self._reader.connections:
            typ, n = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (typ, n + c.msgcount)
        return out

    def _select(self, topic: str | None) -> tuple[str, str]:
        topics = self.topics()
        images = {t: v for t, v in topics.items() if v[0] in IMAGE_TYPES}
        if topic is None:
            if len(images) == 1:
                t = next(iter(images))
                return t, images[t][0]
            raise InputError(f"bag {str(self.path)!r} has {len(images)} image topics; choose one with "
                             f"sensor.topic=TOPIC (its topics: {describe_topics(topics)})")
        if topic not in topics:
            raise InputError(f"bag {str(self.path)!r} has no topic {topic!r}; its topics are: {describe_topics(topics)}")
        typ = topics[topic][0]
        if typ not in IMAGE_TYPES:
            raise InputError(f"topic {topic!r} of bag {str(self.path)!r} holds {typ} messages, not images "
                             f"({' or '.join(IMAGE_TYPES)}); its image topics are: {describe_topics(images)}")
        if topics[topic][1] == 0:
            raise InputError(f"topic {topic!r} of bag {str(self.path)!r} holds no messages")
        return topic, typ

    def frames(self) -> Iterator[tuple[int, int, np.ndarray]]:
        """``(index, timestamp_ns, bgr)`` for each message of the topic, from the first."""
        i = -1
        try:
            for conn, ns, raw in self._reader.messages(connections=self._conns):
                i += 1
                msg = self._reader.deserialize(raw, conn.msgtype)
                yield i, int(ns), to_bgr(msg, conn.msgtype, f"message {i} of {self.topic!r} in {str(self.path)!r}")
        except InputError:
            raise
        except Exception as e:
            raise corrupt(self.path, e, f" at message {i + 1} of {self.topic!r}") from None

    def close(self) -> None:
        reader, self._reader = getattr(self, "_reader", None), None
        if reader is not None and reader.stack is not None:
            reader.close()

    def __enter__(self) -> "BagImages":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_geometry(shape: tuple[int, ...], output_size: tuple[int, int], crop: float | None, where: str) -> None:
    """Refuse frames of another sensor's geometry: smaller than the delivered image (they would be
    upsampled), or of another aspect ratio after the crop (resizing would change mm per pixel
    differently along u and v)."""
    h, w = int(shape[0]), int(shape[1])
    oh, ow = output_size
    c = crop if crop is not None else (0.15 if h > oh else 0.0)
    ch, cw = h - 2 * int(round(h * c)), w - 2 * int(round(w * c))
    smaller = h < oh or w < ow
    aspect = abs((cw / max(ch, 1)) / (ow / oh) - 1.0) > 0.02
    if smaller or aspect:
        raise InputError(f"{where} holds {w}x{h} px images, not the {ow}x{oh} px geometry of the demonstration's sensor "
                         f"(nor a larger frame of its aspect ratio): they come from another sensor or camera mode; "
                         f"replay them against a demonstration recorded with that sensor (and its sensor.output_size)")
