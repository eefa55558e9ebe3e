"""Gel calibration from ball presses: contact circles, the sphere's true gradients inside them,
the colour -> gradient fit (:class:`tkc.shape.model.PolyModel`) and the calibration file.

File (JSON, format ``tkc-shape-calibration`` version 1)::

    {"format": "tkc-shape-calibration", "version": 1, "created": ISO time,
     "ball_mm": [D, ...], "mm_per_px": [su, sv], "image_size": [H, W],
     "background_signature": 4x4x3 mean RGB of the background (another sensor's frames differ),
     "model": {"kind": "poly" | "lut" | "mlp", ...}, "height_gain": k (slopes x k; optional, 1),
     "presses": [{"file", "ball_mm", "circle" | "reason"}], "fit": {...}}
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np

from tkc.errors import ConfigError, InputError
from tkc.fsutil import atomic_write_text
from tkc.shape.circles import Circle, find_circle
from tkc.shape.lut import LutModel
from tkc.shape.mlp import MlpModel
from tkc.shape.model import PolyModel, positions

FORMAT = "tkc-shape-calibration"
VERSION = 1
#: fraction of the contact radius whose pixels are used (the rim is unreliable: the gel bends away).
INNER = 0.8
#: flat (no-contact) pixels are taken beyond this multiple of the contact radius plus SKIRT_MM (the
#: gel around a contact is pulled down too, over a few mm: that skirt is neither sphere nor flat).
OUTER = 1.5
SKIRT_MM = 3.0
#: background signature grid; a background whose signature differs by more (mean abs levels) is
#: another sensor (or another lighting) than the calibration's.
#: a press whose contact circle is less in view than this is refused.
MIN_IN_VIEW = 0.75
LIMIT = 1.05  # a contact reaches the equator at most (5 % for the circle's error)
SIGNATURE_GRID = 4
SIGNATURE_TOLERANCE = 25.0
#: ``balance``: the contact samples are weighed by the inverse of their count in a cell of this
#: BALANCE_GRID x BALANCE_GRID grid over the image (presses near a border count as much as the middle's).
BALANCE_GRID = 6
#: the colour -> slope model kinds (``model.kind`` of the file; ``calibrate(model=...)``): each with
#: ``fit(diff, xy, grad, weight)``, ``predict``, ``predict_factored``, ``as_dict`` and ``from_dict``.
MODEL_KINDS = {"poly": PolyModel, "lut": LutModel, "mlp": MlpModel}
DEFAULT_MODEL = "poly"


def signature(background: np.ndarray) -> np.ndarray:
    """``[4, 4, 3]`` block means of a background frame (levels)."""
    g = SIGNATURE_GRID
    return cv2.resize(background.astype(np.float32), (g, g), interpolation=cv2.INTER_AREA)


@dataclass
class PressResult:
    """One press: its file name, ball, and the circle found or the reason it was not used."""

    name: str
    ball_mm: float
    circle: Circle | None = None
    reason: str = ""
    depth_mm: float = 0.0
    found: Circle | None = None  # the circle found, also when refused (drawn in the picture)

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"file": self.name, "ball_mm": self.ball_mm}
        if self.circle is not None:
            d["circle"] = self.circle.as_dict()
            d["depth_mm"] = round(self.depth_mm, 4)
        else:
            d["reason"] = self.reason
        return d


@dataclass
class Calibration:
    """A fitted gel calibration (see the module docstring for the file)."""

    model: PolyModel | LutModel | MlpModel
    mm_per_px: tuple[float, float]
    image_size: tuple[int, int]
    ball_mm: list[float]
    background_signature: np.ndarray
    presses: list[PressResult] = field(default_factory=list)
    fit: dict[str, Any] = field(default_factory=dict)
    created: str = ""
    source: str = ""  # where it came from: the file it was loaded from, or "simulator"
    height_gain: float = 1.0  #: every slope is scaled by this (:mod:`tkc.shape.scale`; files without it: 1)

    def check_frame(self, image: np.ndarray, what: str) -> None:
        if tuple(image.shape[:2]) != tuple(self.image_size):
            raise InputError(f"{what} is {image.shape[0]}x{image.shape[1]} but the calibration was made on "
                             f"{self.image_size[0]}x{self.image_size[1]} images; calibrate this sensor at this "
                             f"resolution with 'tkc shape calibrate'")

    def check_background(self, background: np.ndarray, what: str = "the background") -> None:
        self.check_frame(background, what)
        diff = float(np.abs(signature(background) - self.background_signature).mean())
        if diff > SIGNATURE_TOLERANCE:
            raise InputError(f"{what} differs from the calibration's background by {diff:.0f} levels on average "
                             f"(another sensor or lighting?); calibrate this sensor with 'tkc shape calibrate'")

    def as_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "created": self.created,
                "ball_mm": self.ball_mm, "mm_per_px": list(self.mm_per_px), "image_size": list(self.image_size),
                "background_signature": np.round(self.background_signature, 2).tolist(),
                "model": self.model.as_dict(), "height_gain": self.height_gain, "presses": [p.as_dict() for p in self.presses], "fit": self.fit}

    def save(self, path: str | Path) -> Path:
        return atomic_write_text(path, json.dumps(self.as_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        """Read a calibration file, or raise InputError (one sentence) if it is missing, corrupt,
        of another format or version, or inconsistent."""
        p = Path(path)
        redo = "re-create it with 'tkc shape calibrate'"
        if not p.is_file():
            raise InputError(f"calibration file {str(p)!r} does not exist; create one with 'tkc shape calibrate'")
        try:
            d = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"calibration file {str(p)!r} is not valid JSON ({e}); {redo}") from None
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise InputError(f"{str(p)!r} is not a tkc shape calibration (no \"format\": \"{FORMAT}\"); {redo}")
        if d.get("version") != VERSION:
            raise InputError(f"calibration file {str(p)!r} has version {d.get('version')!r}, this tkc reads version "
                             f"{VERSION}; {redo}")
        try:
            mm = tuple(float(v) for v in d["mm_per_px"])
            size = tuple(int(v) for v in d["image_size"])
            sig = np.asarray(d["background_signature"], dtype=np.float32)
            ok = (len(mm) == 2 and all(math.isfinite(v) and v > 0 for v in mm) and len(size) == 2
                  and all(v > 0 for v in size) and sig.shape == (SIGNATURE_GRID, SIGNATURE_GRID, 3))
            if not ok:
                raise ValueError("mm_per_px, image_size or background_signature out of range")
            kind = d["model"].get("kind")
            if kind not in MODEL_KINDS:
                raise ValueError(f"unknown model kind {kind!r}, this tkc reads {', '.join(sorted(MODEL_KINDS))}")
            model = MODEL_KINDS[kind].from_dict(d["model"])
            balls = [float(v) for v in d.get("ball_mm", [])]
            gain = float(d.get("height_gain", 1.0))
            if not (math.isfinite(gain) and 0 < gain <= 10):
                raise ValueError(f"height_gain {gain} out of range (0, 10]")
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise InputError(f"calibration file {str(p)!r} is damaged ({type(e).__name__}: {e}); {redo}") from None
        return cls(model, mm, size, balls, sig, [], dict(d.get("fit", {})), str(d.get("created", "")), str(p), gain)


def sphere_slopes(du_px: np.ndarray, dv_px: np.ndarray, ball_mm: float, mm_per_px: tuple[float, float]) -> np.ndarray:
    """True slopes ``[N, 2]`` (dh/du, dh/dv, mm/mm) of a sphere pressed into the gel, at pixel
    offsets from its centre (h positive into the gel, largest at the centre)."""
    x, y = du_px * mm_per_px[0], dv_px * mm_per_px[1]
    r = ball_mm / 2
    z = np.sqrt(np.maximum(r * r - x * x - y * y, 1e-12))
    return np.stack([-x / z, -y / z], 1)


def in_view(c: Circle, shape: tuple[int, int]) -> float:
    """Fraction of the circle's area inside the image."""
    h, w = shape
    g = np.linspace(-1, 1, 41)
    gy, gx = np.meshgrid(g, g, indexing="ij")
    disk = gx ** 2 + gy ** 2 <= 1
    u, v = c.u + c.r * gx[disk], c.v + c.r * gy[disk]
    return float(np.mean((u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)))


def check_press(c: Circle, shape: tuple[int, int], ball_mm: float, mm_per_px: tuple[float, float]) -> str:
    """Why a found circle cannot be used ("" if it can)."""
    h, w = shape
    r_mm = c.r * math.sqrt(mm_per_px[0] * mm_per_px[1])
    if c.r < 5:
        return f"shows a contact of radius {c.r:.1f} px, too small to calibrate on (press deeper)"
    inside = in_view(c, shape)
    if inside < MIN_IN_VIEW:
        return (f"has its contact circle (centre {c.u:.0f}, {c.v:.0f}, radius {c.r:.0f} px) cut by the image border "
                f"({100 * inside:.0f} % of it in view, at least {100 * MIN_IN_VIEW:.0f} % needed); press nearer the middle")
    if r_mm > LIMIT * ball_mm / 2:
        return (f"shows a contact of radius {r_mm:.2f} mm, impossible for a {ball_mm:g} mm ball (at most "
                f"{ball_mm / 2:.2f} mm); check --ball-mm and --mm-per-px")
    return ""


def press_samples(image: np.ndarray, background: np.ndarray, c: Circle, ball_mm: float,
                  mm_per_px: tuple[float, float], rng: np.random.Generator, flat_per_press: int = 4000,
                  inner: float = INNER):
    """``(diff [N, 3], xy [N, 2], slopes [N, 2])``: the sphere inside ``inner * r`` and flat
    pixels beyond ``OUTER * r + SKIRT_MM`` (sub-sampled) of one press."""
    h, w = image.shape[:2]
    diff = (image.astype(np.float64) - background.astype(np.float64)).reshape(-1, 3)
    xy = positions(h, w)
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    du, dv = (uu - c.u).ravel(), (vv - c.v).ravel()
    rr = np.hypot(du, dv)
    rr_mm = np.hypot(du * mm_per_px[0], dv * mm_per_px[1])
    ins = np.nonzero((rr < inner * c.r) & (rr_mm < 0.95 * ball_mm / 2))[0]
    out = np.nonzero(rr > OUTER * c.r + SKIRT_MM / math.sqrt(mm_per_px[0] * mm_per_px[1]))[0]
    out = rng.choice(out, size=min(flat_per_press, len(out)), replace=False) if len(out) else out
    g = np.concatenate([sphere_slopes(du[ins], dv[ins], ball_mm, mm_per_px), np.zeros((len(out), 2))])
    sel = np.concatenate([ins, out])
    return diff[sel], xy[sel], g


def depth_of(c: Circle, ball_mm: float, mm_per_px: tuple[float, float]) -> float:
    """Press depth (mm) of a ball whose contact circle has radius ``c.r``."""
    r = ball_mm / 2
    a = min(c.r * math.sqrt(mm_per_px[0] * mm_per_px[1]), r)
    return r - math.sqrt(r * r - a * a)


def balance_weights(xy: np.ndarray, grad: np.ndarray, grid: int = BALANCE_GRID) -> np.ndarray:
    """``[N]`` sample weights: 1 for the flat samples (``grad`` 0), the inverse of the count of contact
    samples in their cell of a ``grid x grid`` grid over the normalised positions ``xy [N, 2]`` for
    the contact samples (normalised to a mean of 1 over them)."""
    contact = np.any(grad != 0, axis=1)
    ix = np.clip(((np.asarray(xy) + 1) / 2 * grid).astype(int), 0, grid - 1)
    cell = ix[:, 0] * grid + ix[:, 1]
    count = np.bincount(cell[contact], minlength=grid * grid).astype(np.float64)
    w = np.ones(len(xy))
    if contact.any():
        wc = 1.0 / count[cell[contact]]
        w[contact] = wc / wc.mean()
    return w


def calibrate_slopes(presses: Sequence[tuple[str, np.ndarray, float]], background: np.ndarray,
                     mm_per_px: tuple[float, float], seed: int = 0, colour_degree: int = 3,
                     position_degree: int = 3, inner: float = INNER, balance: bool = False,
                     model: str = DEFAULT_MODEL) -> Calibration:
    """Fit the colour -> slope model from ``(name, image, ball_mm)`` presses and their no-contact
    ``background`` (height gain 1: :func:`tkc.shape.calibrate` measures the gain after this).

    ``model``: the colour -> slope model's kind (:data:`MODEL_KINDS`: ``poly``, the polynomial of
    ``colour_degree`` x ``position_degree``; ``lut``, a lookup table; ``mlp``, a small MLP).

    ``balance``: weigh the contact samples by the inverse of their density over the image
    (:func:`balance_weights`), so that the few presses near a border shape the model there as much
    as the many in the middle do (the real GelSLAM presses: held-out diameter error median 5.9 % -> 4.5 %).

    Raises:
        InputError: an image of another size than the background, or no usable press (each
            unusable press is named with its reason).
        ConfigError: an unknown ``model`` kind.
    """
    if model not in MODEL_KINDS:
        raise ConfigError(f"unknown gel model {model!r}; use one of: {', '.join(sorted(MODEL_KINDS))}")
    rng = np.random.default_rng(seed)
    shape = background.shape[:2]
    results: list[PressResult] = []
    samples = []
    for name, img, ball in presses:
        if img.shape[:2] != shape:
            raise InputError(f"press {name!r} is {img.shape[0]}x{img.shape[1]} but the background is "
                             f"{shape[0]}x{shape[1]}; give presses and background from the same sensor and resolution")
        c, reason = find_circle(img, background)
        if c is not None:
            reason = check_press(c, shape, ball, mm_per_px)
        res = PressResult(name, float(ball), None if reason else c, reason, found=c)
        if not reason:
            res.depth_mm = depth_of(c, ball, mm_per_px)
            samples.append(press_samples(img, background, c, ball, mm_per_px, rng, inner=inner))
        results.append(res)
    if not samples:
        why = "; ".join(f"{r.name} {r.reason}" for r in results) or "none given"
        raise InputError(f"no usable ball press: {why}")
    diff = np.concatenate([s[0] for s in samples])
    xy = np.concatenate([s[1] for s in samples])
    g = np.concatenate([s[2] for s in samples])
    weight = balance_weights(xy, g) if balance else None
    if model == "poly":
        fitted = PolyModel.fit(diff, xy, g, weight, colour_degree=colour_degree, position_degree=position_degree)
    else:
        fitted = MODEL_KINDS[model].fit(diff, xy, g, weight)
    res_g = fitted.predict(diff, xy) - g
    contact = np.any(g != 0, axis=1)
    fit = {"samples": int(len(g)), "contact_samples": int(contact.sum()),
           "slope_rms_contact": round(float(np.sqrt((res_g[contact] ** 2).sum(1).mean())), 5),
           "slope_rms_flat": round(float(np.sqrt((res_g[~contact] ** 2).sum(1).mean())), 5) if (~contact).any() else 0.0,
           "balanced": bool(balance)}
    used = sorted({r.ball_mm for r in results if r.circle is not None})
    return Calibration(fitted, (float(mm_per_px[0]), float(mm_per_px[1])), (int(shape[0]), int(shape[1])), used,
                       signature(background), results, fit, _dt.datetime.now().isoformat(timespec="seconds"))


def circles_picture(image: np.ndarray, background: np.ndarray, result: PressResult) -> np.ndarray:
    """RGB picture of one press: the colour change (amplified) with its circle (green: used,
    red: refused, with the reason's first words)."""
    vis = np.clip(image.astype(np.float32) - background.astype(np.float32) + 128, 0, 255).astype(np.uint8)
    vis = np.ascontiguousarray(vis)
    c = result.found
    colour = (0, 220, 0) if result.circle is not None else (230, 0, 0)
    if c is not None:
        cv2.circle(vis, (int(round(c.u)), int(round(c.v))), int(round(c.r)), colour, 1, cv2.LINE_AA)
        cv2.circle(vis, (int(round(c.u)), int(round(c.v))), max(1, int(round(INNER * c.r))), (255, 255, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(vis, (int(round(c.u)), int(round(c.v))), colour, cv2.MARKER_CROSS, 8, 1)
    label = result.name if result.circle is not None else f"{result.name}: refused"
    cv2.putText(vis, label[:40], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    return vis


def contact_sheet(pictures: list[np.ndarray], columns: int = 4) -> np.ndarray:
    """Tile equally sized RGB pictures into one image."""
    h, w = pictures[0].shape[:2]
    rows = (len(pictures) + columns - 1) // columns
    cols = min(columns, len(pictures))
    out = np.zeros((rows * h, cols * w, 3), np.uint8)
    for i, p in enumerate(pictures):
        r, c = divmod(i, cols)
        out[r * h:(r + 1) * h, c * w:(c + 1) * w] = p
    return out
