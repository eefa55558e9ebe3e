"""What the gel's shape adds to every run: the press depth, the contact area and the contact's
tilt of each grasp, and the check that a re-grasp reproduced the demonstrated grasp.

    monitor = ContactMonitor(calibration, axes=((1, 0), (0, -1)))
    monitor.set_demo(goal_image, goal_background)            # the demonstration's own numbers
    stats, shape = monitor.measure(image, background)        # ContactStats, tkc.shape.Shape
    why = monitor.mismatch(stats, max_depth_change_mm=0.5, max_tilt_change_deg=5.0)   # "" if reproduced

Units and frames: the press depth is the reconstructed height's peak (mm, positive into the gel);
the area is the contact's (mm^2, :attr:`tkc.shape.Shape.contact`); the tilt is the slope of the
plane fitted (least squares, from the upper half of the heights; then pixels more than 2 robust
sigmas below it, a recess, or above it, the skirt beyond a tilted face's shallow edge, dropped and
refitted up to 9 times) to the height over the pressed gel (:attr:`tkc.shape.Shape.pressed`: the
contact and its skirt; a tilted face's shallow side is pressed in less than the contact's threshold), in the gripper frame (``axes`` of the sensor calibration, docs/conventions.md):
``tilt_x_deg`` is the tilt about the gripper's x axis (the height rising towards +z by
``tan(tilt_x)`` mm per mm), ``tilt_z_deg`` about its z axis (rising towards +x).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from tkc.shape import reconstruct, SHARED_CALIBRATION
from tkc.shape.calibration import Calibration
from tkc.shape.circles import colour_change

#: fewest contact pixels for a tilt (below: the tilt is 0, the contact a few pixels).
MIN_TILT_PIXELS = 50
#: the plane fit uses at most this many contact pixels (a regular sub-sample).
TILT_SAMPLES = 3000
#: the plane fit drops pixels more than this many robust sigmas off the plane, up to TILT_ROUNDS times.
TRIM_SIGMAS = 2.0
TILT_ROUNDS = 10


@dataclass(frozen=True)
class ContactStats:
    """One frame's press depth (mm), contact area (mm^2) and tilt (deg, gripper frame)."""

    press_depth_mm: float
    contact_area_mm2: float
    tilt_x_deg: float
    tilt_z_deg: float

    def record(self) -> dict[str, float]:
        """The fields of ``iterations.jsonl`` (rounded)."""
        return {"press_depth_mm": round(self.press_depth_mm, 4), "contact_area_mm2": round(self.contact_area_mm2, 2),
                "tilt_x_deg": round(self.tilt_x_deg, 2), "tilt_z_deg": round(self.tilt_z_deg, 2)}


#: drift of the no-contact frame: pixels whose colour changes less (levels) are free gel...
DRIFT_FLOOR = 6.0
#: ... and their difference to the background, blurred by this (px), is the drift.
DRIFT_SIGMA_PX = 12.0
#: ... computed at 1/DRIFT_SCALE of the resolution (it is smooth over 16-40 px).
DRIFT_SCALE = 4


def drift_corrected(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The no-contact ``background`` (uint8 ``[H, W, 3]``) moved to ``image``'s illumination: a
    background taken before the grasp differs from the frame by a smooth drift (the LEDs and gel
    settle differently at each closing; in the simulator the per-capture pattern, offset and gain,
    1-2 levels) that the Poisson integration turns into up to 0.5 mm of false height over a large
    contact. The drift is the frame's difference to the background over the gel that shows no
    contact (colour change below :data:`DRIFT_FLOOR`, 4 px away from any that does), blurred by
    :data:`DRIFT_SIGMA_PX` with the contact masked out (four times wider, then the mean, deep
    inside a contact)."""
    import cv2

    img, bg = image.astype(np.float32), background.astype(np.float32)
    diff = img - bg
    touched = cv2.dilate((colour_change(image, background) > DRIFT_FLOOR).astype(np.uint8),
                         cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9))) > 0
    free = ~touched
    if not free.any():
        return background
    h, w = free.shape
    k = DRIFT_SCALE  # the drift is smooth: estimated at 1/k resolution, then interpolated
    small = (max(1, w // k), max(1, h // k))
    wt = cv2.resize(free.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    num0 = cv2.resize(diff * free[..., None], small, interpolation=cv2.INTER_AREA)
    mean = num0.reshape(-1, 3).sum(0) / max(float(wt.sum()), 1e-6)  # over the free gel
    drift = np.broadcast_to(mean.astype(np.float32), num0.shape).copy()
    for sigma, least in ((4 * DRIFT_SIGMA_PX, 0.05), (DRIFT_SIGMA_PX, 0.2)):  # wide first, the local one over it
        den = cv2.GaussianBlur(wt, (0, 0), sigma / k)
        num = cv2.GaussianBlur(num0, (0, 0), sigma / k)
        ok = den > least
        drift[ok] = num[ok] / den[ok][:, None]
    drift = cv2.resize(drift, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.clip(np.rint(bg + drift), 0, 255).astype(np.uint8)


def fit_tilt(height_mm: np.ndarray, contact: np.ndarray, mm_per_px: tuple[float, float],
             axes: Sequence[Sequence[float]] = ((1.0, 0.0), (0.0, -1.0))) -> tuple[float, float]:
    """``(tilt_x_deg, tilt_z_deg)`` of the plane fitted to ``height_mm [H, W]`` over ``contact [H, W]``
    (module docstring); ``(0, 0)`` for fewer than :data:`MIN_TILT_PIXELS` contact pixels."""
    vv, uu = np.nonzero(contact)
    if len(uu) < MIN_TILT_PIXELS:
        return 0.0, 0.0
    step = max(1, len(uu) // TILT_SAMPLES)
    uu, vv = uu[::step], vv[::step]
    y = height_mm[vv, uu].astype(np.float64)
    a = np.stack([uu * mm_per_px[0], vv * mm_per_px[1], np.ones(len(uu))], 1)
    a[:, :2] -= a[:, :2].mean(0)
    keep = y >= np.median(y)  # start on the upper half: the face, whatever share its recesses take
    for _ in range(TILT_ROUNDS):  # a recess (a gear's gaps, a key's cuts) lies below the face: not its plane
        ak = a[keep]
        c = np.linalg.solve(ak.T @ ak + 1e-9 * np.eye(3), ak.T @ y[keep])  # normal equations: 3 x 3
        res = y - a @ c
        sigma = 1.4826 * float(np.median(np.abs(res[keep]))) + 1e-4
        # symmetric: the skirt beyond a tilted face's shallow edge lies above the face's plane
        # (pressed in where the plane is out of the gel) and flattened the tilt (block 10 deg: 5.9)
        nxt = (res > -TRIM_SIGMAS * sigma) & (res < TRIM_SIGMAS * sigma)
        if nxt.sum() < MIN_TILT_PIXELS or np.array_equal(nxt, keep):
            break
        keep = nxt
    # the height's gradient (mm/mm along the image's u, v) in the gripper frame: axes @ grad
    gx, gz = np.asarray(axes, dtype=np.float64) @ c[:2]
    return math.degrees(math.atan(gz)), math.degrees(math.atan(gx))


def stats_of(shape: Any, axes: Sequence[Sequence[float]] = ((1.0, 0.0), (0.0, -1.0))) -> ContactStats:
    """The :class:`ContactStats` of a reconstructed :class:`tkc.shape.Shape`."""
    pressed = shape.pressed  # the face and its skirt: a tilted face's shallow side
    tx, tz = fit_tilt(shape.height_mm, shape.contact if pressed is None else pressed, shape.mm_per_px, axes)
    return ContactStats(float(shape.depth_mm), float(shape.contact_area_mm2), tx, tz)


def calibration_id(calibration: Calibration) -> str:
    """A short fingerprint of a gel calibration's model and geometry (not its file name or date):
    two calibrations with the same id reconstruct alike."""
    d = calibration.as_dict()
    key = json.dumps({k: d[k] for k in ("model", "mm_per_px", "image_size")}, sort_keys=True)
    return "sha256:" + hashlib.sha256(key.encode()).hexdigest()[:16]


def calibration_info(calibration: Calibration) -> dict[str, Any]:
    """What a demonstration stores of the gel calibration it was recorded with (demo.json
    ``shape_calibration``): its ``id`` (:func:`calibration_id`), ``source`` (the file, or
    ``simulator``) and ``created``."""
    return {"id": calibration_id(calibration), "source": str(getattr(calibration, "source", "") or ""),
            "created": str(calibration.created or "")}


class ContactMonitor:
    """Reconstructs each frame with one gel calibration and compares it with the demonstration.

    Args:
        calibration: the gel calibration (``tkc shape calibrate``, or the simulator's own).
        axes: the sensor calibration's image -> gripper axes (2x2).
        using: a reconstruction model (name or object; default ``poisson``).
    """

    def __init__(self, calibration: Calibration, axes: Sequence[Sequence[float]] = ((1.0, 0.0), (0.0, -1.0)),
                 using: Any = None) -> None:
        self.calibration = calibration
        self.axes = tuple(tuple(float(x) for x in row) for row in axes)
        self.using = using
        self.demo: ContactStats | None = None

    def measure(self, image: np.ndarray, background: np.ndarray) -> tuple[ContactStats, Any]:
        """``(stats, shape)`` of one frame against its no-contact ``background``.

        Raises:
            InputError: a frame of another size than the calibration's, or another sensor's background.
        """
        self.calibration.check_background(background)  # another sensor's: one sentence, before the drift
        shape = reconstruct(image, drift_corrected(image, background), self.calibration, self.using)
        return stats_of(shape, self.axes), shape

    def set_demo(self, image: np.ndarray, background: np.ndarray) -> ContactStats:
        """Measure the demonstration's grasp (the reference of :meth:`mismatch`)."""
        self.demo = self.measure(image, background)[0]
        return self.demo

    def mismatch(self, stats: ContactStats, max_depth_change_mm: float | None,
                 max_tilt_change_deg: float | None) -> str:
        """Why ``stats`` do not reproduce the demonstration's grasp (one clause), or ""; a bound of
        None is not checked, and nothing is without the demonstration's numbers."""
        d = self.demo
        if d is None:
            return ""
        if max_tilt_change_deg is not None:  # first: a tilted face also presses its far edge deeper
            for axis, now, then in (("x", stats.tilt_x_deg, d.tilt_x_deg), ("z", stats.tilt_z_deg, d.tilt_z_deg)):
                if abs(now - then) > max_tilt_change_deg:
                    return (f"the contact is tilted {now:+.1f} deg about {axis} against the demonstration's "
                            f"{then:+.1f} deg (more than loop.max_tilt_change_deg={max_tilt_change_deg:g} apart)")
        if max_depth_change_mm is not None and abs(stats.press_depth_mm - d.press_depth_mm) > max_depth_change_mm:
            return (f"the press depth is {stats.press_depth_mm:.2f} mm against the demonstration's "
                    f"{d.press_depth_mm:.2f} mm (more than loop.max_depth_change_mm={max_depth_change_mm:g} apart)")
        return ""


def for_run(enabled: bool, context: Any, demo: Any, sensor_name: str) -> tuple[ContactMonitor | None, list[str]]:
    """The run's monitor (None: not measured) and the notes to say once: no gel calibration on
    this sensor, no no-contact frame in the demonstration, or a calibration other than the one the
    demonstration was recorded with. The gel calibration is the one the sensor offers in
    ``context.shared`` (:data:`tkc.shape.SHARED_CALIBRATION`: ``sensor.calibration_file``, or the
    simulator's own).

    Raises:
        InputError: the demonstration's frames do not fit the calibration (another size or sensor).
    """
    if not enabled:
        return None, []
    provider = (getattr(context, "shared", None) or {}).get(SHARED_CALIBRATION)
    if provider is None:
        return None, [f"sensor {sensor_name!r} has no gel calibration: press depth, contact area and tilt are not "
                      f"measured (record ball presses, run 'tkc shape calibrate' and pass "
                      f"sensor.calibration_file=CALIB; docs/shape.md)"]
    if demo.background is None:
        return None, ["the demonstration has no no-contact frame (background.png): press depth, contact area and tilt "
                      "are not measured (re-record it with 'tkc demo', which captures one)"]
    calib = provider()
    calib.check_background(demo.background, "the demonstration's no-contact frame")
    calib.check_frame(demo.image, "the demonstration's goal image")
    calibration = getattr(context, "calibration", None)
    monitor = ContactMonitor(calib, getattr(calibration, "axes", ((1.0, 0.0), (0.0, -1.0))))
    monitor.set_demo(demo.image, demo.background)
    notes = []
    then = getattr(demo, "shape_calibration", None)
    now = calibration_info(calib)
    if isinstance(then, dict) and then.get("id") and then["id"] != now["id"]:
        notes.append(f"the gel calibration {now['source'] or now['id']!r} ({now['id']}) differs from the one the "
                     f"demonstration was recorded with ({then.get('source') or '?'!r}, {then['id']}): the "
                     f"demonstration's press depth and tilt are re-measured with this one")
    return monitor, notes


def stamp(demo: Any, context: Any) -> None:
    """Record in ``demo`` (``shape_calibration``) which gel calibration the sensor offers, if any."""
    provider = (getattr(context, "shared", None) or {}).get(SHARED_CALIBRATION)
    if provider is not None:
        demo.shape_calibration = calibration_info(provider())
