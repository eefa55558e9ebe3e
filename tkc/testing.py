"""tkc.testing: the plugin conformance kit -- checks a plugin against its contract in
:mod:`tkc.interfaces` with synthetic data whose answer is known, so a wrong plugin fails here, in
one sentence, instead of deep in a run (or, worse, with a silently wrong motion).

A plugin author runs it in their own pytest, over the plugins their distribution registers::

    import pytest
    from tkc import testing

    @pytest.mark.parametrize("plugin", testing.registered(dist="my-tkc-plugin"), ids=str)
    def test_conformance(plugin):
        testing.assert_conforms(plugin)

``tkc plugins --check`` runs the quick part (:func:`check`, ``hardware=False``) for every
registered plugin and reports one line per plugin. What is checked:

* descriptor: ``describe`` and ``describe_one`` exist; the result is a list of
  :class:`~tkc.types.DenseDescriptors` with torch tensors; ``u``/``v`` are increasing pixel
  coordinates of the grid (not grid indices); all finite; a textured image shifted by a known
  number of pixels is recovered from the descriptors by nearest-neighbour matching; the
  registration field (its own ``field()`` or its descriptors projected, :func:`check_field`) is
  ``[H, W, C]``, finite, and moves with the image;
* correspondence: a known translation of an image is recovered from a reference descriptor
  (normalised patches); the result is a :class:`~tkc.types.Matches` of the right shapes, with
  scores in [0, 1] and finite locations (a match without one is marked invalid);
* solver: ``solve`` returns a :class:`~tkc.types.SolverResult` (inliers ``[K]`` bool or None; tkc
  0.1's ``(pose, rms)`` tuple fails); a finite pose and a numeric rms (NaN never, ``inf`` = no fit) for every input; a known
  rigid motion is recovered exactly from clean pairs, in the contract's direction
  (``current ~ T.apply(goal)``), with ~0 RMS; with outliers the solver either still recovers the
  motion or says the fit is bad (an RMS that the pipeline refuses) -- never a tight fit for a
  wrong motion;
* sensor / robot: the :class:`~tkc.interfaces.Device` lifecycle (``connect`` / ``disconnect``
  idempotent, ``is_connected`` following them, ``with`` disconnecting on an exception), a sensor's
  frame type; real hardware (``is_hardware``) only with ``hardware=True``.

The ``check_*`` functions take a plugin instance and raise :class:`ConformanceError` (an
``AssertionError``); :func:`check` builds a registered plugin from its config option as
``tkc run`` would (``options={...}``: values for its node, e.g. an option it requires) and returns
one :class:`CheckResult` per check.
"""
from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import torch

from tkc import alignment as al
from tkc import registry
from tkc.app import compose
from tkc.contact import ContactEstimator
from tkc.errors import ConfigError, HardwareError, InputError, TkcError
from tkc.field import field_of
from tkc.geometry import SensorCalibration
from tkc.interfaces import Robot, Sensor
from tkc.profiles import sensor_geometry
from tkc.registration import ContactResult, Pyramid, RegistrationContext
from tkc.types import DenseDescriptors, Matches, Pose2D, SolverResult
from tkc.validation import show_value

_UNSET = object()

__all__ = [
    "ConformanceError", "CheckResult", "registered", "check", "assert_conforms", "build",
    "check_descriptor", "check_correspondence", "check_solver", "check_device",
    "check_search", "check_refiner", "check_verifier", "moved_fields",
    "textured_image", "shifted_pair", "PatchDescriptor", "assert_says",
]

IMAGE_SIZE = (240, 320)  # the GelSight Mini's delivered size (H, W)
SHIFT_PX = (16.0, -8.0)  # (du, dv): content moves right and up; a multiple of every usual grid stride


class ConformanceError(AssertionError):
    """A plugin does not keep its contract; the message says what and how to fix it."""


@dataclass
class CheckResult:
    """Outcome of one check: ``status`` is ``ok``, ``failed``, ``skipped`` or ``broken`` (cannot be
    imported or built)."""

    plugin: str
    check: str
    status: str
    message: str = ""

    def __str__(self) -> str:
        return f"{self.plugin} {self.check}: {self.status}" + (f" ({self.message})" if self.message else "")


def _fail(msg: str) -> None:
    raise ConformanceError(msg)


# ---- the facts of a one-sentence error -----------------------------------------------------------


def _token(fragment: str) -> str:
    """A regex of ``fragment`` as a whole token (not part of a longer key, word or number)."""
    return rf"(?<![\w.-]){re.escape(fragment)}(?![\w]|\.\d)"


def assert_says(message: Any, *, key: str | None = None, value: Any = _UNSET, allowed: str | Sequence[str] = (),
                source: str | None = None, says: str | Sequence[str] = ()) -> str:
    """Assert that a user-facing error states its facts, whatever the wording around them: one line
    and no traceback; the dotted ``key`` it is about (a whole key: ``loop.tau`` is not
    ``loop.tau_mm``); the ``value`` given, as a config writes it (a string as written, quoted or not;
    ``-1``, ``[1, 2]``, ``null``); what is ``allowed`` and the other fragments it ``says`` (each
    fragment present); ``source``, where the value came from (``"the override loop.tau_mm=-1"``,
    a file's path). Returns the message.

    Args:
        message: the message, the exception, or pytest's ``ExceptionInfo`` of it.
    """
    exc = getattr(message, "value", None)
    text = str(exc if isinstance(exc, BaseException) else message)
    assert "\n" not in text.strip() and "Traceback" not in text, f"not one sentence: {text!r}"
    if key is not None:
        assert re.search(_token(key), text), f"the message does not name the key {key!r}: {text!r}"
    if value is not _UNSET:
        shown = [value, repr(value)] if isinstance(value, str) else [show_value(value)]
        assert any(re.search(_token(v), text) for v in shown), f"the message does not give the value {shown[0]}: {text!r}"
    for part in ([allowed] if isinstance(allowed, str) else list(allowed)) + ([says] if isinstance(says, str) else list(says)):
        assert part in text, f"the message does not say {part!r}: {text!r}"
    if source is not None:
        assert source in text, f"the message does not say where the value came from ({source!r}): {text!r}"
    return text


# ---- synthetic data -------------------------------------------------------------------------------

def textured_image(size: tuple[int, int] = IMAGE_SIZE, seed: int = 0, margin: int = 0) -> np.ndarray:
    """A uint8 ``[H + 2*margin, W + 2*margin, 3]`` RGB image with texture at several scales
    (distinct per channel), so that every patch is distinctive."""
    h, w = size[0] + 2 * margin, size[1] + 2 * margin
    rng = np.random.default_rng(seed)
    acc = torch.zeros(1, 3, h, w)
    for cell, amp in ((24, 1.0), (9, 0.7), (4, 0.4)):
        small = torch.from_numpy(rng.standard_normal((1, 3, h // cell + 2, w // cell + 2))).float()
        acc += amp * torch.nn.functional.interpolate(small, size=(h, w), mode="bicubic", align_corners=False)
    img = acc[0].permute(1, 2, 0).numpy()
    img = (img - img.mean()) / (img.std() + 1e-9)
    return np.clip(128 + 45 * img, 0, 255).astype(np.uint8)


def shifted_pair(shift_px: tuple[float, float] = SHIFT_PX, size: tuple[int, int] = IMAGE_SIZE,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(goal, current)``: two windows of one texture; a goal pixel ``(u, v)`` shows in the
    current image at ``(u + du, v + dv)`` (integer shifts)."""
    du, dv = int(round(shift_px[0])), int(round(shift_px[1]))
    m = max(abs(du), abs(dv)) + 1
    big = textured_image(size, seed, margin=m)
    h, w = size
    goal = big[m:m + h, m:m + w]
    cur = big[m - dv:m - dv + h, m - du:m - du + w]
    return np.ascontiguousarray(goal), np.ascontiguousarray(cur)


def _interior_points(size: tuple[int, int], shift: tuple[float, float], n: int = 4) -> np.ndarray:
    h, w = size
    us = np.linspace(0.3 * w, 0.7 * w, n)
    vs = np.linspace(0.3 * h, 0.7 * h, n)
    pts = np.array([[u, v] for v in vs for u in us])
    return pts[(pts[:, 0] + shift[0] > 8) & (pts[:, 0] + shift[0] < w - 8)
               & (pts[:, 1] + shift[1] > 8) & (pts[:, 1] + shift[1] < h - 8)]


class PatchDescriptor:
    """A reference descriptor for testing correspondences: mean-free, unit-norm RGB patches of
    ``patch`` px on a grid of ``stride`` px (exactly shift-covariant)."""

    name = "testing_patches"

    def __init__(self, patch: int = 9, stride: int = 2) -> None:
        self.patch, self.stride = int(patch), int(stride)

    def describe(self, images: Sequence[np.ndarray]) -> list:
        out = []
        for im in images:
            x = torch.from_numpy(np.ascontiguousarray(im)).float().permute(2, 0, 1)[None] / 255.0
            p = self.patch
            cols = torch.nn.functional.unfold(x, p, padding=p // 2, stride=self.stride)  # [1, 3p^2, L]
            h, w = x.shape[-2:]
            gh, gw = (h - 1) // self.stride + 1, (w - 1) // self.stride + 1
            d = cols[0].reshape(3, p * p, gh * gw)
            d = d - d.mean(1, keepdim=True)
            d = d.reshape(3 * p * p, gh, gw)
            d = d / torch.linalg.vector_norm(d, dim=0, keepdim=True).clamp_min(1e-6)
            u = torch.arange(gw, dtype=torch.float32) * self.stride
            v = torch.arange(gh, dtype=torch.float32) * self.stride
            out.append(DenseDescriptors(d, u, v, (int(h), int(w)), image=im))
        return out

    def describe_one(self, image: np.ndarray):
        return self.describe([image])[0]


# ---- checks on instances ---------------------------------------------------------------------------

def _nearest_match(goal, current, pts: np.ndarray) -> np.ndarray:
    q = goal.at(pts).float()
    q = q / torch.linalg.vector_norm(q, dim=1, keepdim=True).clamp_min(1e-12)
    sims = current.dot(q) / current.norms()[None]
    h, w = current.grid_shape
    idx = sims.argmax(dim=1).cpu().numpy()
    u = current.u.detach().cpu().double().numpy()
    v = current.v.detach().cpu().double().numpy()
    return np.stack([u[idx % w], v[idx // w]], axis=1)


def _check_dense(d: Any, size: tuple[int, int], who: str) -> None:
    if not isinstance(d, DenseDescriptors):
        _fail(f"{who} returned {type(d).__name__}, not tkc.types.DenseDescriptors")
    for field in ("desc", "u", "v"):
        if not isinstance(getattr(d, field), torch.Tensor):
            _fail(f"{who}: DenseDescriptors.{field} is a {type(getattr(d, field)).__name__}, not a torch.Tensor "
                  f"(wrap arrays with torch.from_numpy)")
    for field in ("desc", "u", "v"):
        if getattr(d, field).is_floating_point() and not bool(torch.isfinite(getattr(d, field)).all()):
            _fail(f"{who}: DenseDescriptors.{field} holds non-finite values (NaN or inf); descriptors and their "
                  f"pixel coordinates must be finite")
    if d.desc.ndim != 3 or d.u.ndim != 1 or d.v.ndim != 1:
        _fail(f"{who}: desc must be [C, h, w] and u [w], v [h]; got {tuple(d.desc.shape)}, {tuple(d.u.shape)}, "
              f"{tuple(d.v.shape)}")
    c, gh, gw = d.desc.shape
    if (gh, gw) != (len(d.v), len(d.u)):
        _fail(f"{who}: desc is [C, {gh}, {gw}] but there are {len(d.v)} v and {len(d.u)} u values; cell (iy, ix) "
              f"describes pixel (u[ix], v[iy])")
    if tuple(int(x) for x in d.image_size) != tuple(size):
        _fail(f"{who}: image_size is {tuple(d.image_size)}, the image was {tuple(size)} (H, W)")
    h, w = size
    for axis, vals, n in (("u", d.u, w), ("v", d.v, h)):
        a = vals.detach().cpu().double().numpy()
        if len(a) > 1 and not np.all(np.diff(a) > 0):
            _fail(f"{who}: {axis} must be strictly increasing")
        step = float(np.median(np.diff(a))) if len(a) > 1 else 1.0
        if a.min() < -0.5 - step or a.max() > n - 0.5 + step:
            _fail(f"{who}: {axis} spans [{a.min():.1f}, {a.max():.1f}], outside the {n}-px image")
        if len(a) > 1 and a.max() - a.min() < 0.5 * (n - 1):
            _fail(f"{who}: {axis} spans only [{a.min():.1f}, {a.max():.1f}] for a {n}-px image: {axis} must be the "
                  f"pixel coordinate of each grid {'column' if axis == 'u' else 'row'}, not its grid index")


def check_descriptor(model: Any, shift_px: tuple[float, float] = SHIFT_PX, size: tuple[int, int] = IMAGE_SIZE) -> None:
    """A descriptor keeps the contract and its grid is in pixels: a known image shift is
    recovered by nearest-neighbour matching of its descriptors."""
    for meth in ("describe", "describe_one"):
        if not callable(getattr(model, meth, None)):
            _fail(f"descriptor {type(model).__name__} has no {meth}(); subclass tkc.interfaces.DescriptorModel "
                  f"(which provides describe_one)")
    goal, cur = shifted_pair(shift_px, size)
    out = model.describe([goal, cur])
    if not isinstance(out, (list, tuple)) or len(out) != 2:
        _fail(f"describe([2 images]) must return a list of 2 DenseDescriptors, got {type(out).__name__}"
              f"{'' if not hasattr(out, '__len__') else f' of {len(out)}'}")
    for d in out:
        _check_dense(d, size, "describe")
    one = model.describe_one(goal)
    _check_dense(one, size, "describe_one")
    if tuple(one.desc.shape) != tuple(out[0].desc.shape):
        _fail(f"describe_one gives {tuple(one.desc.shape)} but describe gives {tuple(out[0].desc.shape)}")
    a, b = one.desc.detach().float().flatten(1), out[0].desc.detach().float().flatten(1)
    cos = torch.nn.functional.cosine_similarity(a, b, dim=0, eps=1e-12)
    if float(cos.mean()) < 0.99:
        _fail(f"an image described alone and in a batch of two differs (mean cosine {float(cos.mean()):.3f}): each "
              f"image's descriptors must not depend on the other images of the batch")
    gd, cd = out
    pts = _interior_points(size, shift_px)
    found = _nearest_match(gd, cd, pts)
    step = float(np.median(np.diff(cd.u.detach().cpu().double().numpy()))) if len(cd.u) > 1 else 1.0
    tol = max(3.0, 1.5 * step)
    err = np.linalg.norm(found - (pts + np.asarray(shift_px)), axis=1)
    if np.mean(err <= tol) < 0.6:
        rec = np.median(found - pts, axis=0)
        _fail(f"a texture shifted by ({shift_px[0]:+.0f}, {shift_px[1]:+.0f}) px is recovered as "
              f"({rec[0]:+.1f}, {rec[1]:+.1f}) px by matching its descriptors (tolerance {tol:.1f} px): check that "
              f"u/v are pixel coordinates of the cells and that desc[:, iy, ix] describes pixel (u[ix], v[iy])")
    check_field(model, shift_px, size)


def check_field(model: Any, shift_px: tuple[float, float] = SHIFT_PX, size: tuple[int, int] = IMAGE_SIZE) -> None:
    """The descriptor's registration field (its own ``field()``, or its descriptors projected by
    :class:`tkc.field.DescriptorField`) is ``[H, W, C]``, finite, and moves with the image: the
    current field shifted back by the known shift matches the goal's better than shifted the
    other way (a field in another frame, transposed or mirrored fails)."""
    goal, cur = shifted_pair(shift_px, size)
    fn, _ = field_of(model, lambda im, bg: model.describe_one(im), goal, None)
    g, c = np.asarray(fn(goal, None)), np.asarray(fn(cur, None))
    for name, f in (("goal", g), ("current", c)):
        if f.ndim != 3 or f.shape[:2] != tuple(size):
            _fail(f"the registration field must be [H, W, C] = [{size[0]}, {size[1]}, C], got {list(f.shape)} for the {name}")
        if not np.isfinite(f).all():
            _fail("the registration field holds NaN or inf values: every value must be finite")
    du, dv = int(round(shift_px[0])), int(round(shift_px[1]))
    m = max(abs(du), abs(dv)) + 8
    h, w = size

    def cos(su: int, sv: int) -> float:
        a = g[m:h - m, m:w - m]
        b = c[m + sv:h - m + sv, m + su:w - m + su]
        den = math.sqrt(float((a * a).sum()) * float((b * b).sum()))
        return float((a * b).sum()) / den if den > 0 else 0.0

    right, wrong = cos(du, dv), cos(-du, -dv)
    if not (right > 0.5 and right > wrong + 0.1):
        _fail(f"the registration field does not move with the image: shifted by ({du:+d}, {dv:+d}) px it matches the "
              f"goal's with cosine {right:.2f} (the opposite shift {wrong:.2f}); field(image) must be [H, W, C] on the "
              f"image's own pixel grid, row v, column u")


def check_correspondence(corr: Any, shift_px: tuple[float, float] = SHIFT_PX, size: tuple[int, int] = IMAGE_SIZE,
                         descriptor: Any = None) -> None:
    """A correspondence finds goal keypoints in an image translated by a known shift."""
    if not callable(getattr(corr, "match", None)):
        _fail(f"correspondence {type(corr).__name__} has no match(goal, current, goal_uv)")
    descriptor = descriptor or PatchDescriptor()
    goal, cur = shifted_pair(shift_px, size)
    gd, cd = descriptor.describe([goal, cur])
    pts = _interior_points(size, shift_px)
    m = corr.match(gd, cd, pts.copy())
    if not isinstance(m, Matches):
        _fail(f"match returned {type(m).__name__}, not tkc.types.Matches")
    k = len(pts)
    cu, sc = np.asarray(m.current_uv, dtype=float), np.asarray(m.scores, dtype=float)
    if cu.shape != (k, 2) or sc.shape != (k,) or np.asarray(m.goal_uv).shape != (k, 2):
        _fail(f"for {k} keypoints, Matches must hold goal_uv/current_uv [{k}, 2] and scores [{k}]; got "
              f"{np.asarray(m.goal_uv).shape}, {cu.shape}, {sc.shape}")
    if m.valid is not None and np.asarray(m.valid).shape != (k,):
        _fail(f"Matches.valid must be None or [{k}] bool, got shape {np.asarray(m.valid).shape}")
    valid = np.ones(k, bool) if m.valid is None else np.asarray(m.valid, bool)
    if not np.isfinite(cu[valid]).all():
        bad = int((~np.isfinite(cu[valid]).all(axis=1)).sum())
        _fail(f"{bad} of {int(valid.sum())} valid matches have a non-finite current_uv (NaN or inf): mark a match "
              f"that has no location invalid (Matches.valid) instead")
    if not np.all(np.isfinite(sc)) or sc.min() < -1e-6 or sc.max() > 1 + 1e-6:
        _fail(f"scores must be finite confidences in [0, 1], got [{np.nanmin(sc):.3f}, {np.nanmax(sc):.3f}]")
    err = np.linalg.norm(cu - (pts + np.asarray(shift_px)), axis=1)
    ok = err <= 2.5
    if np.mean(ok) < 0.8:
        rec = np.median(cu - pts, axis=0)
        _fail(f"an image translated by ({shift_px[0]:+.0f}, {shift_px[1]:+.0f}) px: {int(ok.sum())} of {k} keypoints "
              f"found within 2.5 px (median shift found ({rec[0]:+.1f}, {rec[1]:+.1f}) px); current_uv must be pixels "
              f"(u, v) of the current image")


def _solve(solver: Any, g: np.ndarray, c: np.ndarray, s: np.ndarray) -> tuple[Any, float]:
    res = solver.solve(g, c, s)
    if isinstance(res, (tuple, list)):
        _fail(f"solve() returned a {type(res).__name__} (the contract before tkc 0.2); return "
              f"tkc.types.SolverResult(pose, rms, inliers) with inliers [K] bool (None = all pairs)")
    if not isinstance(res, SolverResult):
        _fail(f"solve() must return tkc.types.SolverResult(pose, rms, inliers), got {type(res).__name__}")
    if res.inliers is not None and np.asarray(res.inliers).shape != (len(g),):
        _fail(f"SolverResult.inliers must be None or [{len(g)}] bool for {len(g)} pairs, got shape "
              f"{np.asarray(res.inliers).shape}")
    return res.pose, float(res.rms)


def _check_finite_fit(pose: Any, rms: float, given: str) -> None:
    """A solver's pose is finite and its rms is a number (``inf`` = no fit is allowed, NaN is not)."""
    vals = (float(pose.x_mm), float(pose.z_mm), float(pose.theta_deg))
    if not all(math.isfinite(v) for v in vals) or math.isnan(rms):
        _fail(f"{given} give the non-finite pose ({vals[0]}, {vals[1]}, {vals[2]}) with rms {rms} mm: a pose must be "
              f"finite (NaN never fails a bound); return rms=inf to say there is no fit")


def check_solver(solver: Any, seed: int = 0) -> None:
    """A solver recovers a known motion from clean pairs, and never reports a tight fit for a
    wrong motion when some pairs are outliers."""
    rng = np.random.default_rng(seed)
    lo, hi = int(getattr(solver, "min_points", 2)), getattr(solver, "max_points", None)
    truth = Pose2D(1.2, -0.7, 4.0)
    k = lo if hi is not None and hi <= lo else min(8, hi or 8)
    g = rng.uniform(-5, 5, (k, 2))
    c = truth.apply(g)
    pose, rms = _solve(solver, g, c, np.full(k, 0.9))
    if not hasattr(pose, "x_mm"):
        _fail(f"solve() must return a tkc.types.Pose2D first, got {type(pose).__name__}")
    _check_finite_fit(pose, rms, f"{k} exact pairs")
    inv = truth.inverse()
    d = math.hypot(pose.x_mm - truth.x_mm, pose.z_mm - truth.z_mm)
    if d > 1e-3 or abs(pose.theta_deg - truth.theta_deg) > 1e-2:
        hint = (" (that is the inverse: return T with current ~ T.apply(goal))"
                if math.hypot(pose.x_mm - inv.x_mm, pose.z_mm - inv.z_mm) < 1e-3 else "")
        _fail(f"{k} exact pairs of the motion (+1.200 mm, -0.700 mm, +4.00 deg) give ({pose.x_mm:+.3f} mm, "
              f"{pose.z_mm:+.3f} mm, {pose.theta_deg:+.2f} deg){hint}")
    if not (rms >= 0 and rms < 1e-3):
        _fail(f"an exact fit must report rms ~0 mm, got {rms}")
    if hi is not None and hi < 8:
        return  # a minimal solver (e.g. two points) cannot reject outliers: nothing more to ask
    k = 12
    g = rng.uniform(-5, 5, (k, 2))
    c = truth.apply(g)
    bad = rng.choice(k, 3, replace=False)
    c[bad] += rng.uniform(2.5, 4.0, (3, 2)) * rng.choice([-1, 1], (3, 2))
    s = np.full(k, 0.9)
    s[bad] = 0.5
    pose, rms = _solve(solver, g, c, s)
    _check_finite_fit(pose, rms, f"{k} pairs with 3 outliers")
    d = math.hypot(pose.x_mm - truth.x_mm, pose.z_mm - truth.z_mm)
    wrong = d > 0.05 or abs(pose.theta_deg - truth.theta_deg) > 0.3
    if wrong and not (rms >= 0.3 or not math.isfinite(rms)):
        _fail(f"with 3 outliers among {k} pairs it returns ({pose.x_mm:+.3f}, {pose.z_mm:+.3f}, {pose.theta_deg:+.2f}) "
              f"for the motion (+1.200, -0.700, +4.00) with rms {rms:.3f} mm: a wrong motion must come with a large "
              f"rms (the pipeline refuses it), or reject the outliers")


def check_device(dev: Any, kind: str | None = None) -> None:
    """The Device lifecycle: connect/disconnect idempotent, is_connected follows them, ``with``
    disconnects even on an exception; a sensor's frames are uint8 [H, W, 3]."""
    kind = kind or ("sensor" if isinstance(dev, Sensor) else "robot" if isinstance(dev, Robot) else "device")
    for meth in ("connect", "disconnect", "__enter__", "__exit__"):
        if not callable(getattr(dev, meth, None)):
            _fail(f"{kind} {type(dev).__name__} has no {meth}(); subclass tkc.interfaces.{kind.capitalize()}")
    if not hasattr(dev, "is_connected") or not hasattr(dev, "is_hardware"):
        _fail(f"{kind} {type(dev).__name__} has no is_connected / is_hardware; subclass tkc.interfaces.Device")
    if dev.is_connected:
        _fail(f"{kind} is connected right after construction; open the device in connect(), not __init__")
    try:
        dev.connect()
        dev.connect()  # idempotent
        if not dev.is_connected:
            _fail(f"is_connected is False after connect(); override is_connected or call super().connect()")
        if kind == "sensor":
            img = dev.capture()
            if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                _fail(f"capture() must return a uint8 [H, W, 3] RGB numpy array, got "
                      f"{type(img).__name__} {getattr(img, 'dtype', '')} {getattr(img, 'shape', '')}")
    finally:
        dev.disconnect()
    dev.disconnect()  # idempotent
    if dev.is_connected:
        _fail("is_connected is True after disconnect(); override is_connected or call super().disconnect()")
    try:
        with dev as entered:
            if entered is not dev:
                _fail("__enter__ must return the device itself")
            if not dev.is_connected:
                _fail("not connected inside 'with device:'")
            raise _Probe()
    except _Probe:
        pass
    if dev.is_connected:
        _fail("still connected after an exception inside 'with device:'; __exit__ must disconnect")


class _Probe(Exception):
    pass


# ---- registration stages: a field moved by a known rigid warp ---------------------------------------

#: the known motion of the stage checks: 4 deg about the sensor's centre, then (+12, -7) px
STAGE_WARP = (4.0, (12.0, -7.0))


def moved_fields(channels: int = 1, seed: int = 0, size: tuple[int, int] = IMAGE_SIZE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(goal, current, warp)``: a textured float32 field ``[H, W, C]`` and the same field moved by
    ``warp`` (:data:`STAGE_WARP`; ``2x3``, full-resolution goal -> current pixels, as every stage
    returns: ``current(W x) = goal(x)``)."""
    import cv2

    img = textured_image(size, seed).astype(np.float32)
    g = (img - img.mean((0, 1))) / (img.std((0, 1)) + 1e-6)
    g = np.ascontiguousarray(np.concatenate([g] * (channels // 3 + 1), axis=2)[..., :channels])
    theta, shift = STAGE_WARP
    w = al.rotation_warp(theta, tuple(SensorCalibration().center_px), shift)
    c = cv2.warpAffine(g, w, (size[1], size[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    c = c if c.ndim == 3 else c[..., None]
    return g, np.ascontiguousarray(c, dtype=np.float32), w


def warp_error_px(a: np.ndarray, b: np.ndarray, size: tuple[int, int] = IMAGE_SIZE) -> float:
    """Largest distance between where two ``2x3`` warps put the corners of the central half of the image, px."""
    h, w = size
    pts = np.array([[w / 4, h / 4, 1], [3 * w / 4, h / 4, 1], [w / 4, 3 * h / 4, 1], [3 * w / 4, 3 * h / 4, 1]]).T
    return float(np.max(np.hypot(*((np.asarray(a, float) - np.asarray(b, float)) @ pts))))


def _check_warp(x: Any, who: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64) if x is not None else None
    if a is None or a.shape != (2, 3) or not np.isfinite(a).all():
        _fail(f"{who} must return finite 2x3 warps (full-resolution goal -> current pixels), got "
              f"{type(x).__name__} {getattr(a, 'shape', '')}")
    return a


def check_search(search: Any) -> None:
    """A search proposes the known warp of :func:`moved_fields` among its first three candidates
    (within 8 px: its grid's precision), in the contract's frame: full-resolution goal -> current
    pixels (a warp inverted, or at the search's own scale, fails)."""
    ctx = RegistrationContext()
    goal, cur, truth = moved_fields()
    warps = search.propose(search.prepare(Pyramid(goal), ctx), Pyramid(cur), ctx)
    if not isinstance(warps, (list, tuple)) or not warps:
        _fail(f"propose() must return a non-empty list of 2x3 warps for a textured field, got {warps!r:.80}")
    if len(warps) > ctx.candidates:
        _fail(f"propose() returned {len(warps)} warps; at most context.candidates = {ctx.candidates}")
    errs = [warp_error_px(_check_warp(w, "propose()"), truth) for w in warps[:3]]
    if min(errs) > 8.0:
        inv = np.linalg.inv(np.vstack([truth, [0, 0, 1]]))[:2]
        hint = (" (it is the inverse: return goal -> current, current(W x) ~ goal(x))"
                if warp_error_px(_check_warp(warps[int(np.argmin(errs))], "propose()"), inv) < 8.0 else
                " (return warps in full-resolution pixels, goal -> current)")
        _fail(f"the search did not find a known motion of 4 deg and (+12, -7) px: its best of the first three "
              f"candidates is {min(errs):.1f} px off{hint}")


def check_refiner(refiner: Any) -> None:
    """A refiner started 2.5 px and 0.8 deg off the known warp of :func:`moved_fields` ends within
    0.5 px of it at 2 and at 1 px per cell, for a 1- and a 3-channel field (an inverse or a warp at
    the refiner's own scale fails)."""
    for channels in (1, 3):
        goal, cur, truth = moved_fields(channels)
        start = al.rotation_warp(STAGE_WARP[0] + 0.8, tuple(SensorCalibration().center_px),
                                 (STAGE_WARP[1][0] + 2.0, STAGE_WARP[1][1] - 1.5))
        for scale in (2, 1):
            out = refiner.refine(al.shrink(goal, scale), al.shrink(cur, scale), start.copy(), scale)
            if out is None:
                _fail(f"refine() failed (None) on a clean textured {channels}-channel pair at {scale} px per cell")
            err = warp_error_px(_check_warp(out, "refine()"), truth)
            if err > 0.5:
                _fail(f"refine() at {scale} px per cell ({channels} channel(s)) ended {err:.2f} px from a known motion "
                      f"it started {warp_error_px(start, truth):.1f} px from: return the refined warp in "
                      f"full-resolution goal -> current pixels (current(W x) ~ goal(x))")


def check_verifier(verifier: Any) -> None:
    """With the default search and refiner, a verifier verifies the known motion of
    :func:`moved_fields` (unambiguous, its pose within 0.05 mm and 0.2 deg of the truth in the
    gripper frame) and does not verify an unrelated field."""
    goal, cur, truth = moved_fields()
    calib = SensorCalibration()
    ce = ContactEstimator(calib, verifier=verifier, field=lambda im, bg: im)
    ce.set_goal(goal, None)
    res = ce.estimate(cur)
    if not isinstance(res, ContactResult):
        _fail(f"judge() must return a tkc.registration.ContactResult, got {type(res).__name__}")
    want = al.warp_to_pose(truth, calib)
    if not res.verified or res.ambiguous or res.best is None:
        _fail(f"a textured field moved by a known motion was not verified as unambiguous "
              f"(verified={res.verified}, ambiguous={res.ambiguous}: {res.reason or 'no reason'})")
    p = res.best.pose
    if not (math.hypot(p.x_mm - want.x_mm, p.z_mm - want.z_mm) < 0.05 and abs(p.theta_deg - want.theta_deg) < 0.2):
        _fail(f"the verdict's best pose ({p.x_mm:+.3f} mm, {p.z_mm:+.3f} mm, {p.theta_deg:+.2f} deg) is not the known "
              f"motion ({want.x_mm:+.3f}, {want.z_mm:+.3f}, {want.theta_deg:+.2f}): best.pose is the goal -> current "
              f"motion in the gripper plane (tkc.alignment.warp_to_pose of the warp)")
    other, _, _ = moved_fields(seed=7)
    res2 = ce.estimate(other)
    if res2.verified and not res2.ambiguous:
        _fail("an unrelated textured field was verified as the goal moved: the verdict must refuse what does not match")


CHECKS: dict[str, Callable[..., None]] = {
    "descriptor": check_descriptor, "correspondence": check_correspondence, "solver": check_solver,
    "search": check_search, "refiner": check_refiner, "verifier": check_verifier,
    "sensor": check_device, "robot": check_device,
}


# ---- registered plugins ----------------------------------------------------------------------------

def registered(kind: str | None = None, dist: str | None = None) -> list:
    """The registered plugins (:class:`tkc.registry.PluginInfo`, ``str()`` = ``kind=name``) of one
    kind and/or one distribution -- the parameters of a conformance test."""
    out = []
    for k in ([kind] if kind else registry.KINDS):
        for p in registry.available(k):
            if dist is None or registry.normalize_dist(p.dist) == registry.normalize_dist(dist):
                out.append(_Named(p))
    return out


class _Named:
    def __init__(self, info: Any) -> None:
        self.info = info

    def __getattr__(self, item: str) -> Any:
        return getattr(self.info, item)

    def __str__(self) -> str:
        return f"{self.info.kind}={self.info.name}"

    __repr__ = __str__


def build(kind: str, name: str, overrides: Sequence[str] = (), run_dir: str | Path | None = None,
          options: Mapping[str, Any] | None = None) -> Any:
    """Build a registered plugin from its config option as ``tkc run {kind}={name}`` would (task
    ``gear``, so that the simulator has an object); ``options`` replace values of its node (a
    required option, a serial number, a file)."""
    node, ctx = _node(kind, name, overrides, run_dir)
    node.update(options or {})
    return registry.build(kind, node, ctx)


def _node(kind: str, name: str, overrides: Sequence[str] = (), run_dir: str | Path | None = None) -> tuple[dict, Any]:
    """The composed config node of ``kind=name`` (sensor calibration left out) and a BuildContext."""
    cfg = compose("config", [f"{kind}={name}", *overrides])

    calib = sensor_geometry(cfg.get("sensor") or {})
    ctx = registry.BuildContext(task=cfg.get("task") or {}, seed=0,
                                run_dir=Path(run_dir or tempfile.mkdtemp(prefix="tkc-check-")), calibration=calib)
    node = {k: v for k, v in dict(cfg[kind]).items() if not (kind == "sensor" and k in ("calibration", "profile"))}
    return node, ctx


def check(plugin: Any, name: str | None = None, hardware: bool = False,
          options: Mapping[str, Any] | None = None) -> CheckResult:
    """Import, build and check one registered plugin (``check(info)`` or ``check(kind, name)``).

    ``options``: values for its config node (``{"serial": "D20001"}``), e.g. an option it requires.
    Statuses: ``broken`` (it cannot be imported: a bug or a missing dependency), ``skipped`` (it
    cannot be built or checked here, with the reason: a required option not given, a missing file
    or weights (InputError), real hardware without ``hardware=True``), ``failed`` (it breaks its contract, its
    option YAML does not fit its constructor, or it raises an error of its own -- a HardwareError
    from a device that is not real hardware or was asked to be checked) or ``ok``.
    """
    kind, name = (plugin, name) if name is not None else (plugin.kind, plugin.name)
    label = f"{kind}={name}"
    try:
        factory = registry.load(kind, name)
    except TkcError as e:
        return CheckResult(label, "import", "broken", str(e))
    real = bool(getattr(factory, "is_hardware", False))
    try:
        node, ctx = _node(kind, name)
        node.update(options or {})
        missing = [k for k, v in node.items() if isinstance(v, str) and v == "???"]
        if missing:
            opts = ", ".join(f"{k!r}: ..." for k in missing)
            return CheckResult(label, "build", "skipped", f"it needs the option(s) {', '.join(missing)}; check it with "
                                                          f"testing.assert_conforms(plugin, options={{{opts}}})")
        obj = registry.build(kind, node, ctx)
    except InputError as e:  # a file it needs is not here (weights, a bag)
        return CheckResult(label, "build", "skipped", f"cannot build it here: {e}")
    except HardwareError as e:
        if real and not hardware:
            return CheckResult(label, "build", "skipped", f"real hardware, not here: {e}")
        return CheckResult(label, "build", "failed", f"HardwareError: {e}")
    except TkcError as e:  # its option YAML does not fit its constructor (a typo), or it refuses its own options
        return CheckResult(label, "build", "failed", f"{type(e).__name__}: {e}")
    except Exception as e:
        return CheckResult(label, "build", "failed", f"{type(e).__name__}{registry.where(e)}: {e}")
    if kind in ("sensor", "robot") and bool(getattr(obj, "is_hardware", False)) and not hardware:
        return CheckResult(label, "lifecycle", "skipped", "real hardware: run with hardware=True next to the device")
    fn = CHECKS[kind]
    what = fn.__name__.replace("check_", "")
    try:
        fn(obj)
    except ConformanceError as e:
        return CheckResult(label, what, "failed", str(e))
    except InputError as e:  # a file it needs is not here (a bag, frames)
        return CheckResult(label, what, "skipped", f"cannot check it here: {e}")
    except ConfigError as e:  # a descriptor missing what it needs here (a gel calibration)
        if kind == "descriptor":
            return CheckResult(label, what, "skipped", f"cannot check it here: {e}")
        return CheckResult(label, what, "failed", f"{type(e).__name__}: {e}")
    except Exception as e:  # the plugin raised (a HardwareError of a device checked here too): its contract fails
        return CheckResult(label, what, "failed", f"{type(e).__name__}{registry.where(e)}: {e}")
    return CheckResult(label, what, "ok")


def assert_conforms(plugin: Any, name: str | None = None, hardware: bool = False,
                    options: Mapping[str, Any] | None = None) -> None:
    """:func:`check` for pytest: raises :class:`ConformanceError` unless ok; a plugin that
    cannot be built here is skipped (``pytest.skip``) with the reason. ``options``: values for its
    config node (``assert_conforms(plugin, options={"serial": "D20001"})``)."""
    r = check(plugin, name, hardware=hardware, options=options)
    if r.status == "skipped":
        import pytest

        pytest.skip(str(r))
    if r.status != "ok":
        raise ConformanceError(str(r))
