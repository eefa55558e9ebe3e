"""The demonstration artifact: goal image, K keypoints, gripper width, sensor calibration.

On disk (format version 1), a folder::

    DEMO/
      demo.json   {"format": "tkc-demo", "version": 1, "task": "gear",
                   "keypoints_uv": [[u, v], ...], "gripper_width_mm": 30.0,
                   "calibration": {...}, "image": "goal.png", "source": "sim", "created": ISO-8601}
      goal.png    the goal image, RGB, exactly as the sensor adapter delivered it
      background.png  optional: a frame with nothing in contact (gripper open), same size;
                  listed as "background" in demo.json; used for background subtraction

demo.json may hold ``"shape_calibration": {"id": "sha256:...", "source": FILE or "simulator",
"created": ISO-8601}``: the gel calibration it was recorded with (docs/shape.md).

Keypoints are (u, v) = (column, row) pixels of goal.png.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import cv2
import numpy as np

from tkc.errors import ConfigError, InputError
from tkc.fsutil import atomic_write_bytes, atomic_write_text, disk_full, quiet_native_stderr, relative_inside
from tkc.geometry import SensorCalibration
from tkc.images import check_image_size
from tkc.schema import _is_number, _optional_str, check_format, check_object, field_error
from tkc.types import Image

FORMAT = "tkc-demo"
VERSION = 1


def read_image(path: str | Path) -> Image:
    """Read an image file as uint8 ``[H, W, 3]`` RGB, or raise InputError."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"image {str(p)!r} does not exist; check the path")

    grey = False
    with quiet_native_stderr():  # a corrupt PNG: tkc's sentence below, not libpng's line
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if img is not None and not (img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8):
            grey = img.ndim == 2 or img.shape[2] == 1
            img = cv2.imread(str(p), cv2.IMREAD_COLOR)  # OpenCV's conversion to 8-bit BGR
    if img is None:
        raise InputError(f"image {str(p)!r} could not be read as an image; give a PNG or JPEG file")

    check_image_size(img.shape, f"image {str(p)!r}")  # before anything allocates per pixel
    if grey:  # after fd 2 is restored: inside quiet_native_stderr the warning went to /dev/null
        _warn_greyscale(p)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


_GREYSCALE_WARNED: set[str] = set()


def _warn_greyscale(p: Path) -> None:
    """Once per folder: a greyscale file is used as RGB with three equal channels."""
    folder = str(p.parent)
    if folder in _GREYSCALE_WARNED:
        return
    _GREYSCALE_WARNED.add(folder)
    import sys

    print(f"tkc: warning: image {str(p)!r} is greyscale; it is used as RGB with three equal channels (a GelSight "
          f"image is colour: check the camera's settings; said once per folder)",
          file=sys.stderr)


def write_image(path: str | Path, image: Image) -> None:
    """Write a uint8 RGB image (PNG by extension), atomically: whole or absent, and a symbolic link
    at ``path`` is replaced, never written through."""
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(Path(path).suffix or ".png", bgr)  # encoded in memory: a full disk is an OSError
    if not ok:  # (ENOSPC) from the write below, never libpng's own "Write Error" line
        raise InputError(f"could not write image {str(path)!r}; give a .png or .jpg file name")
    try:
        atomic_write_bytes(path, buf.tobytes())
    except OSError as e:
        if disk_full(e):  # the command names its folder and what was kept
            raise
        raise InputError(f"could not write image {str(path)!r} ({e.strerror or type(e).__name__}); check that the "
                         f"folder is writable") from None


def check_keypoints(keypoints_uv: Any, image_size: tuple[int, int], what: str = "keypoints") -> np.ndarray:
    """Validate keypoints ``[K, 2]`` (u, v) against an image size ``(H, W)``."""
    try:
        kp = np.asarray(keypoints_uv, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a list of [u, v] pixel pairs, got {keypoints_uv!r}") from None
    if kp.ndim != 2 or kp.shape[1] != 2 or len(kp) == 0:
        raise InputError(f"{what} must be a list of [u, v] pixel pairs, got {keypoints_uv!r}")
    h, w = image_size
    bad = [i for i, (u, v) in enumerate(kp) if not (0 <= u <= w - 1 and 0 <= v <= h - 1)]
    if bad:
        raise InputError(
            f"{what} {[kp[i].tolist() for i in bad]} lie outside the {w}x{h} image; "
            f"u must be in [0, {w - 1}] and v in [0, {h - 1}]"
        )
    return kp


#: keypoints closer than this (px) are one point to a solver: a rotation cannot be measured from them
MIN_KEYPOINT_SEPARATION_PX = 5.0


def closest_pair(keypoints_uv: np.ndarray) -> tuple[int, int, float] | None:
    """``(i, j, distance px)`` of the two closest keypoints, or None for fewer than two."""
    kp = np.asarray(keypoints_uv, dtype=np.float64).reshape(-1, 2)
    if len(kp) < 2:
        return None
    d = np.hypot(*(kp[:, None, :] - kp[None, :, :]).transpose(2, 0, 1))
    d[np.diag_indices(len(kp))] = np.inf
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return int(min(i, j)), int(max(i, j)), float(d[i, j])


def check_separation(keypoints_uv: np.ndarray, what: str, then: str,
                     min_px: float = MIN_KEYPOINT_SEPARATION_PX) -> None:
    """Raise InputError if two keypoints lie closer than ``min_px`` (coincident keypoints give a
    solver no rotation: the paper's two-point solver then returns theta = 0); ``then``: what to do."""
    pair = closest_pair(keypoints_uv)
    if pair is None or pair[2] >= min_px:
        return
    i, j, dist = pair
    kp = np.asarray(keypoints_uv, dtype=np.float64).reshape(-1, 2)
    raise InputError(f"{what} {i} ({kp[i, 0]:g}, {kp[i, 1]:g}) and {j} ({kp[j, 0]:g}, {kp[j, 1]:g}) are {dist:.1f} px "
                     f"apart, closer than {min_px:g} px: the rotation cannot be measured from them; {then}")


@dataclass
class Demonstration:
    """A demonstrated grasp.

    Attributes:
        image: goal image, uint8 ``[H, W, 3]`` RGB.
        keypoints_uv: ``[K, 2]`` goal keypoints (u, v) in pixels.
        gripper_width_mm: demonstrated finger opening, mm.
        calibration: the sensor calibration in force when it was recorded.
        task: task name.
        source: "sim", "robot" or free text.
        background: the no-contact frame (fingers open), or None.
        shape_calibration: the gel calibration it was recorded with (``id``, ``source``, ``created``:
            :func:`tkc.shape.contact_stats.calibration_info`), or None (none configured).
    """

    image: Image
    keypoints_uv: np.ndarray
    gripper_width_mm: float
    calibration: SensorCalibration = field(default_factory=SensorCalibration)
    task: str = ""
    source: str = ""
    created: str = ""
    background: Image | None = None
    shape_calibration: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        self.keypoints_uv = check_keypoints(self.keypoints_uv, self.image.shape[:2])
        if self.background is not None and self.background.shape != self.image.shape:
            raise InputError(
                f"the background frame is {'x'.join(map(str, self.background.shape))} but the goal image is "
                f"{'x'.join(map(str, self.image.shape))}; capture both with the same sensor settings"
            )

    @property
    def image_size(self) -> tuple[int, int]:
        return int(self.image.shape[0]), int(self.image.shape[1])

    def save(self, folder: str | Path) -> Path:
        """Write ``demo.json`` and ``goal.png`` into ``folder`` (created)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_image(folder / "goal.png", self.image)
        if self.background is not None:
            write_image(folder / "background.png", self.background)
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "task": self.task,
            "keypoints_uv": np.round(self.keypoints_uv, 3).tolist(),
            "gripper_width_mm": float(self.gripper_width_mm),
            "calibration": self.calibration.as_dict(),
            "image": "goal.png",
            **({"background": "background.png"} if self.background is not None else {}),
            "source": self.source,
            "created": self.created or _dt.datetime.now().isoformat(timespec="seconds"),
            **({"shape_calibration": dict(self.shape_calibration)} if self.shape_calibration else {}),
        }

        atomic_write_text(folder / "demo.json", json.dumps(meta, indent=2))
        return folder

    @staticmethod
    def load(folder: str | Path) -> "Demonstration":
        """Read a demonstration folder (or its demo.json), or raise InputError."""
        p = Path(folder)
        if p.is_file() and p.name == "demo.json":
            p = p.parent
        meta_path = p / "demo.json"
        if not meta_path.is_file():
            raise InputError(
                f"no demonstration at {str(p)!r} (expected {str(meta_path)!r}); record one with "
                f"'tkc demo' or point task.demo at a folder holding demo.json"
            )
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"demonstration file {str(meta_path)!r} is not valid JSON ({e}); re-record it") from None
        meta = check_demo_meta(meta, meta_path)  # every field's type: one sentence naming it
        image = read_image(p / meta.get("image", "goal.png"))
        background = read_image(p / meta["background"]) if meta.get("background") else None
        calib = meta["calibration"]  # checked by check_demo_meta
        if tuple(calib.image_size) != image.shape[:2]:
            calib = dataclasses.replace(calib, image_size=tuple(image.shape[:2]))
        return Demonstration(
            image=image,
            keypoints_uv=check_keypoints(meta["keypoints_uv"], image.shape[:2], f"keypoints of {str(meta_path)!r}"),
            gripper_width_mm=float(meta["gripper_width_mm"]),
            calibration=calib,
            task=str(meta.get("task", "")),
            source=str(meta.get("source", "")),
            created=str(meta.get("created", "")),
            background=background,
            shape_calibration=meta.get("shape_calibration"),
        )


def demo_calibration(meta: Mapping[str, Any], path: Any, fix: str) -> SensorCalibration:
    """The ``calibration`` of a parsed ``demo.json``, checked by the calibration's schema (the one
    formatter: ``calibration.axes must be ..., got ... (from 'DEMO/demo.json')``; missing: the
    GelSight Mini's defaults).

    Raises:
        InputError: that sentence, with ``fix``.
    """
    try:
        return SensorCalibration.from_config(meta.get("calibration"), "calibration", source=lambda _: repr(str(path)))
    except ConfigError as e:
        raise InputError(f"{e}; {fix}") from None


def check_demo_meta(meta: Any, path: Any) -> dict[str, Any]:
    """Validate a parsed ``demo.json``; returns it, its ``calibration`` a :class:`SensorCalibration`."""
    fix = "fix it or re-record the demonstration with 'tkc demo'"
    meta = check_object(meta, path, "tkc demonstration", fix)
    check_format(meta, path, FORMAT, VERSION, fix, "tkc demonstration")
    for key in ("keypoints_uv", "gripper_width_mm"):
        if key not in meta:
            raise InputError(f"{str(path)!r} lacks the field \"{key}\"; {fix}")
    kp = meta["keypoints_uv"]
    if not (isinstance(kp, list) and kp and all(isinstance(p, list) and len(p) == 2 and all(_is_number(x) for x in p)
                                                for p in kp)):
        raise field_error(path, '"keypoints_uv"', kp, "a non-empty list of [u, v] pixel pairs of numbers", fix)
    w = meta["gripper_width_mm"]
    if not _is_number(w) or w < 0:
        raise field_error(path, '"gripper_width_mm"', w, "a finite number of millimetres >= 0", fix)
    for key in ("image", "background"):
        v = meta.get(key)
        if key in meta and not (isinstance(v, str) and v.strip() or key == "background" and v is None):
            raise field_error(path, f'"{key}"', v, "the file name of a PNG next to demo.json, e.g. \"goal.png\"", fix)
        if isinstance(v, str) and v.strip():  # next to demo.json: never an absolute path or '..'
            relative_inside(v, f'{str(path)!r}: "{key}"', 'the file name of a PNG next to demo.json, e.g. "goal.png"')
    for key in ("task", "source", "created"):
        _optional_str(meta, path, key, fix)
    meta["calibration"] = demo_calibration(meta, path, fix)
    gel = meta.get("shape_calibration")
    if gel is not None:
        if not (isinstance(gel, dict) and isinstance(gel.get("id"), str) and gel["id"].strip()):
            raise field_error(path, '"shape_calibration"', gel,
                              'an object with the gel calibration\'s "id" (and "source", "created")', fix)
        for key in ("source", "created"):
            if key in gel and gel[key] is not None and not isinstance(gel[key], str):
                raise field_error(path, f'"shape_calibration".{key}', gel[key], "a string", fix)
    return meta
