"""Whole-contact alignment of two tactile images of one object.

The contact is what moves with the object: the band-passed difference between a sensor image
and the no-contact (background) frame. This module aligns two such contact images with a
rigid warp of the image plane about the gripper's rotation centre:

* :func:`search` — global, rotation-aware: every angle of a grid within the rotation prior and
  every translation (FFT-based masked correlation, Padfield 2012) on a coarse map; it keeps the
  whole score volume so that a second, clearly different optimum (one period along a repeating
  structure) can be found;
* :func:`refine` — sub-pixel direct alignment from a start pose (inverse-compositional
  Gauss-Newton with a contrast gain, :class:`GoalAligner`: the goal's side computed once per goal);
* :func:`score` — the verification score of a pose: correlation of the warped goal contact
  with the current one over the overlap, and how much of the goal's contact the overlap holds;
* :func:`information` — the Gauss-Newton information matrix of the alignment at a pose (image
  gradients times the warp Jacobian), whose weak eigen-directions are the motions the contact
  does not constrain (straight ridges, a featureless relief).

Warps are ``2x3`` float64 matrices ``W`` in pixels of the full sensor image, mapping a goal pixel
``(u, v)`` to the current pixel showing the same point of the object: ``current(W x) ~ goal(x)``.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import cv2
import numpy as np

from tkc.geometry import SensorCalibration
from tkc.types import Image, Pose2D


def contact_image(image: Image, background: Image | None, sigma_px: float = 1.0,
                  highpass_px: float = 12.0) -> np.ndarray:
    """The contact of one sensor image: ``[H, W, 3]`` float32, zero mean locally.

    ``image - background`` (or the image alone when there is no background frame) band-passed:
    a Gaussian blur of ``sigma_px`` minus one of ``highpass_px`` — keeps the edges and relief,
    drops the sensor's fixed vignetting and slow illumination drift.
    """
    diff = image.astype(np.float32)
    if background is not None:
        diff = diff - background.astype(np.float32)
    return band_pass(diff, sigma_px, highpass_px)


def band_pass(x: np.ndarray, sigma_px: float, highpass_px: float, exact: bool = False) -> np.ndarray:
    """``x`` (``[H, W(, C)]`` float32) blurred by ``sigma_px`` (0: not blurred) minus its blur of
    ``highpass_px``: keeps edges and relief, drops slow illumination drift. The wide blur is
    :func:`smooth` (``exact``: the full-resolution Gaussian); the result has ``x``'s shape."""
    low = (cv2.GaussianBlur(x, (0, 0), sigma_px) if sigma_px > 0 else x).reshape(x.shape)
    wide = cv2.GaussianBlur(x, (0, 0), highpass_px) if exact else smooth(x, highpass_px)
    return low - wide.reshape(x.shape)


def smooth(x: np.ndarray, sigma_px: float) -> np.ndarray:
    """A wide Gaussian blur, computed on a 4x smaller grid and resized back (the result is smooth
    at that scale anyway; ~10x cheaper than the full-resolution kernel)."""
    if sigma_px < 8:
        return cv2.GaussianBlur(x, (0, 0), sigma_px)
    h, w = x.shape[:2]
    small = cv2.resize(x, (w // 4, h // 4), interpolation=cv2.INTER_AREA)
    out = cv2.resize(cv2.GaussianBlur(small, (0, 0), sigma_px / 4), (w, h), interpolation=cv2.INTER_LINEAR)
    return out.reshape(x.shape)


def contact_strength(image: Image, background: Image, scale: int = 4, sigma_px: float = 2.0,
                     highpass_px: float = 16.0, floor: bool = True) -> np.ndarray:
    """How much each place differs from the no-contact frame: ``[H//scale, W//scale]`` float32.

    The difference ``image - background`` band-passed (Gaussian blur of ``sigma_px`` minus one of
    ``highpass_px``: keeps edges and relief, drops slow illumination drift), its absolute value
    summed over the colour channels, minus its median (the noise floor; most of a tactile image
    is not touched), clipped at 0, area-downsampled by ``scale`` (``floor=False``: the sum itself).
    """
    diff = image.astype(np.float32) - background.astype(np.float32)
    d = band_pass(diff, sigma_px, highpass_px, exact=True)
    s = np.abs(d).sum(axis=2)
    if floor:
        s = np.maximum(s - np.median(s), 0.0)
    h, w = s.shape
    return cv2.resize(s, (max(1, w // scale), max(1, h // scale)), interpolation=cv2.INTER_AREA)


def contact_magnitude(image: Image, background: Image | None, sigma_px: float = 1.5,
                      highpass_px: float = 12.0) -> np.ndarray:
    """How strongly each place is touched: ``[H, W, 1]`` float32, locally zero-mean.

    The length over the colour channels of :func:`contact_image`, band-passed once more. Unsigned,
    so it does not depend on which LED lights a slope — the same edge looks alike wherever it lies
    on the sensor and however deep it is pressed, which the signed colour image does not.
    """
    c = contact_image(image, background, sigma_px, highpass_px)
    m = np.sqrt((c * c).sum(2))
    return band_pass(m, 0.0, highpass_px)[..., None]


def normalise(contact: np.ndarray, window_px: float = 8.0, floor: float | None = None) -> np.ndarray:
    """Soft local contrast normalisation: ``contact * sqrt(E) / (E + floor^2)``, ``E = blur(|contact|^2)``.

    Where there is structure (E >> floor^2) this is ``contact / sqrt(E)``: strong structure (a deep
    groove) and weak structure (shallow cuts) weigh alike in a correlation. Where there is only
    noise (E << floor^2) the gain falls to zero, so the sensor's per-grasp pattern on flat gel does
    not dominate the score. ``floor``: three times the image's noise level, estimated as the
    median absolute value (most of a tactile image is not touched).
    """
    e = (contact * contact).sum(2) if contact.ndim == 3 else contact * contact
    if floor is None:
        floor = 3.0 * float(np.median(np.abs(contact))) + 1e-6
    local = cv2.GaussianBlur(e, (0, 0), window_px)
    gain = np.sqrt(local) / (local + floor * floor)  # ~1/sqrt(local) on structure, -> 0 on flat gel
    return contact * (gain[..., None] if contact.ndim == 3 else gain)


def shrink(x: np.ndarray, scale: int) -> np.ndarray:
    """Area-downsample ``[H, W(, C)]`` by an integer ``scale``."""
    if scale == 1:
        return x
    h, w = x.shape[:2]
    return as_vectors(cv2.resize(x, (w // scale, h // scale), interpolation=cv2.INTER_AREA), x)


def rotation_warp(theta_deg: float, center: tuple[float, float], shift: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """``2x3`` warp: rotate by ``theta_deg`` (counter-clockwise in (u, v) axes) about ``center``, then shift."""
    t = math.radians(theta_deg)
    c, s = math.cos(t), math.sin(t)
    r = np.array([[c, -s], [s, c]])
    cu, cv = center
    off = np.array([cu, cv]) - r @ np.array([cu, cv]) + np.asarray(shift, float)
    return np.hstack([r, off[:, None]])


def warp_angle_deg(warp: np.ndarray) -> float:
    return math.degrees(math.atan2(warp[1, 0], warp[0, 0]))


_PX_MM: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _px_mm(calib: SensorCalibration) -> tuple[np.ndarray, np.ndarray]:
    """``(px -> mm matrix, its inverse)`` of a calibration (:meth:`SensorCalibration.px_to_mm_matrix`),
    computed once per calibration (the same arrays as computing them per call: a verdict converts
    ~20 warps)."""
    key = (tuple(map(float, calib.mm_per_px)), tuple(map(float, calib.center_px)),
           tuple(float(v) for row in calib.axes for v in row))
    got = _PX_MM.get(key)
    if got is None:
        m = calib.px_to_mm_matrix()
        got = _PX_MM[key] = (m, np.linalg.inv(m))
        if len(_PX_MM) > 64:  # many calibrations in one process (tests): keep it bounded
            _PX_MM.pop(next(iter(_PX_MM)))
    return got


def warp_to_pose(warp: np.ndarray, calib: SensorCalibration) -> Pose2D:
    """Object motion (goal -> current) in the gripper plane (mm, deg) of an image warp."""
    m, inv = _px_mm(calib)
    return Pose2D.from_matrix(m @ np.vstack([warp, [0.0, 0.0, 1.0]]) @ inv)


def pose_to_warp(pose: Pose2D, calib: SensorCalibration) -> np.ndarray:
    """The image warp of an object motion (inverse of :func:`warp_to_pose`)."""
    m, inv = _px_mm(calib)
    return (inv @ pose.matrix() @ m)[:2]


def _pad_fft(x: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return np.fft.rfft2(x, s=shape, axes=(0, 1))


@dataclass
class SearchResult:
    """The score volume of :func:`search`.

    Attributes:
        thetas_deg: ``[T]`` angles searched (image axes, counter-clockwise).
        scores: ``[T, 2S+1, 2S+1]`` correlation per angle and shift (cells; ``-inf`` where the
            overlap is too small or the shift beyond ``max_shift``); index ``[t, S+dv, S+du]``.
        scale: sensor pixels per cell.
        center_px: rotation centre (full-image pixels).
        best: ``(t, dv, du)`` index of the best score.
    """

    thetas_deg: np.ndarray
    scores: np.ndarray
    scale: int
    center_px: tuple[float, float]

    @property
    def max_shift(self) -> int:
        return (self.scores.shape[1] - 1) // 2

    @property
    def best(self) -> tuple[int, int, int]:
        return tuple(int(i) for i in np.unravel_index(int(np.argmax(self.scores)), self.scores.shape))  # type: ignore[return-value]

    @property
    def best_score(self) -> float:
        return float(self.scores.max())

    def warp(self, index: tuple[int, int, int] | None = None) -> np.ndarray:
        """Full-resolution warp of a volume index (default: the best)."""
        t, iv, iu = self.best if index is None else index
        s = self.max_shift
        return rotation_warp(float(self.thetas_deg[t]), self.center_px, ((iu - s) * self.scale, (iv - s) * self.scale))

    def peaks(self, min_separation_px: float, count: int = 4) -> list[tuple[tuple[int, int, int], float]]:
        """Local maxima of the volume, best first, each at least ``min_separation_px`` (sensor pixels,
        translation at the best angle of each) from every better one: ``[(index, score), ...]``."""
        vol = self.scores
        finite = np.where(np.isfinite(vol), vol, -np.inf)
        # a local maximum over angle and shift (3x3x3 neighbourhood)
        pad = np.pad(finite, 1, constant_values=-np.inf)
        t, h, w = finite.shape
        neigh = np.full_like(finite, -np.inf)
        for dt in (-1, 0, 1):
            for dv in (-1, 0, 1):
                for du in (-1, 0, 1):
                    if dt == dv == du == 0:
                        continue
                    neigh = np.maximum(neigh, pad[1 + dt:1 + dt + t, 1 + dv:1 + dv + h, 1 + du:1 + du + w])
        # a maximum of the score, not of the search window: every neighbour scored (one on the
        # window's border or beside an unscored, too-small overlap only looks like a peak)
        scored = np.isfinite(pad[1:-1])  # [T, h+2, w+2]: which shifts (and the border) are scored
        interior = np.ones_like(finite, bool)
        for dv in (-1, 0, 1):
            for du in (-1, 0, 1):
                interior &= scored[:, 1 + dv:1 + dv + h, 1 + du:1 + du + w]
        is_max = (finite >= neigh) & np.isfinite(finite) & interior
        idx = np.argwhere(is_max)
        vals = finite[is_max]
        order = np.argsort(-vals)
        out: list[tuple[tuple[int, int, int], float]] = []
        sep_cells = min_separation_px / self.scale
        for o in order:
            i = tuple(int(x) for x in idx[o])
            if all(math.hypot(i[1] - j[1], i[2] - j[2]) >= sep_cells for j, _ in out):
                out.append((i, float(vals[o])))  # type: ignore[arg-type]
                if len(out) >= count:
                    break
        return out


@dataclass
class SearchPlan:
    """The goal's side of :func:`search`, computed once per goal (a task); :meth:`search` scores
    each current image against it. Per angle the spectra of the rotated, weighted goal contact and the overlap
    terms that do not depend on the current image (its mask is all ones).

    Attributes:
        shape: ``(h, w, C)`` of the shrunk contact images it was made for.
        fft_shape: padded FFT size; ``max_shift``: cells searched each way.
        thetas_deg: ``[T]`` angles; ``center_px``, ``scale``: as :func:`search`'s.
        goal_spectra: per angle, the rfft of the rotated weighted goal ``[C]`` planes.
        mask_spectra: per angle, the rfft of the rotated weight map.
        goal_energy, overlap: per angle ``[2S+1, 2S+1]``: the goal's energy and weight inside each
            shift's overlap.
        total_weight: per angle, the rotated weight map's sum.
    """

    shape: tuple[int, int, int]
    fft_shape: tuple[int, int]
    max_shift: int
    thetas_deg: np.ndarray
    center_px: tuple[float, float]
    scale: int
    goal_spectra: list[np.ndarray]
    mask_spectra: list[np.ndarray]
    goal_energy: list[np.ndarray]
    overlap: list[np.ndarray]
    total_weight: list[float]

    def search(self, current: np.ndarray, min_overlap: float = 0.3) -> SearchResult:
        """:func:`search` of ``current`` (``[h, w, C]``, shrunk like the goal) against the planned goal."""
        h, w, c = self.shape
        if current.shape[:2] != (h, w):
            raise ValueError(f"current contact {current.shape[:2]} does not match the search plan's {(h, w)}")
        c3 = current.reshape(h, w, c).astype(np.float32)
        s, shape = self.max_shift, self.fft_shape
        fc = _pad_fft(c3, shape)                        # current, per channel
        fc2 = _pad_fft((c3 * c3).sum(2), shape)        # current energy
        vols = np.full((len(self.thetas_deg), 2 * s + 1, 2 * s + 1), -np.inf)
        for ti in range(len(self.thetas_deg)):
            p = _window(np.fft.irfft2((self.goal_spectra[ti] * fc).sum(2), s=shape), s, shape)
            qc = _window(np.fft.irfft2(self.mask_spectra[ti] * fc2, s=shape), s, shape)
            qg, n = self.goal_energy[ti], self.overlap[ti]
            den = np.sqrt(np.clip(qg, 0, None) * np.clip(qc, 0, None))
            ok = (n >= min_overlap * self.total_weight[ti]) & (den > 1e-9)
            vols[ti] = np.where(ok, p / np.where(ok, den, 1.0), -np.inf)
        return SearchResult(self.thetas_deg, vols, self.scale, self.center_px)


def _window(a: np.ndarray, s: int, shape: tuple[int, int]) -> np.ndarray:
    sel = np.r_[-s:s + 1]
    return a[np.ix_(sel % shape[0], sel % shape[1])]


def plan_search(goal: np.ndarray, center_px: tuple[float, float], scale: int, thetas_deg: np.ndarray,
                max_shift_px: float, goal_weight: np.ndarray | None = None) -> SearchPlan:
    """The goal's part of :func:`search` (see :class:`SearchPlan`); ``goal`` is ``[h, w, C]``
    shrunk by ``scale``."""
    h, w = goal.shape[:2]
    c = goal.shape[2] if goal.ndim == 3 else 1
    g3 = goal.reshape(h, w, c).astype(np.float32)
    pairs = vector_pairs(goal)
    s = max(1, int(round(max_shift_px / scale)))
    shape = (h + s + 1, w + s + 1)
    fm = _pad_fft(np.ones((h, w), np.float32), shape)  # the current's mask (all valid)
    center = ((center_px[0] + 0.5) / scale - 0.5, (center_px[1] + 0.5) / scale - 0.5)
    wgt = np.ones((h, w), np.float32) if goal_weight is None else goal_weight.astype(np.float32)
    plan = SearchPlan((h, w, c), shape, s, np.asarray(thetas_deg, float), center_px, scale, [], [], [], [], [])
    for th in thetas_deg:
        m = rotation_warp(float(th), center)
        gr = cv2.warpAffine(g3, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0).reshape(h, w, c)
        if pairs:  # a vector field turned with the goal: its components turn too
            gr = rotate_vectors(gr, m[:, :2], pairs)
        mr = cv2.warpAffine(wgt, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
        # corr(a, b)(s) = sum_x a(x) b(x + s)  ->  irfft(conj(A) B)
        fmr = _pad_fft(mr, shape)
        plan.goal_spectra.append(np.conj(_pad_fft(gr * mr[..., None], shape)))
        plan.mask_spectra.append(np.conj(fmr))
        plan.goal_energy.append(_window(np.fft.irfft2(np.conj(_pad_fft((gr * gr).sum(2) * mr, shape)) * fm, s=shape), s, shape))
        plan.overlap.append(_window(np.fft.irfft2(np.conj(fmr) * fm, s=shape), s, shape))
        plan.total_weight.append(float(mr.sum()))
    return plan


def search(goal: np.ndarray, current: np.ndarray, center_px: tuple[float, float], scale: int,
           thetas_deg: np.ndarray, max_shift_px: float, min_overlap: float = 0.3,
           goal_weight: np.ndarray | None = None) -> SearchResult:
    """Score every rotation in ``thetas_deg`` and every shift up to ``max_shift_px``.

    Args:
        goal, current: contact images ``[h, w, C]`` already shrunk by ``scale``.
        center_px: rotation centre in full-image pixels.
        min_overlap: shifts whose overlap holds less than this fraction of the goal are not scored.
        goal_weight: optional ``[h, w]`` weights of the goal's cells (default 1).
    The score is the cosine of the two contact images over the overlap (zero-mean by their band-pass).
    For many current images of one goal, plan once (:func:`plan_search`) and call
    :meth:`SearchPlan.search` for each.
    """
    return plan_search(goal, center_px, scale, thetas_deg, max_shift_px, goal_weight).search(current, min_overlap)


@dataclass(frozen=True)
class Repeat:
    """A translation under which the goal's contact repeats itself (a period of a lattice, the
    spacing of parallel ridges).

    Attributes:
        shift_px: ``(du, dv)`` in full-resolution goal pixels: ``goal(x + shift) ~ goal(x)``.
        ncc: the goal's correlation with itself shifted so, over the overlap.
        valley: the lowest correlation on the straight path from no shift to ``shift``.
    """

    shift_px: tuple[float, float]
    ncc: float
    valley: float


def repeats(goal: np.ndarray, center_px: tuple[float, float], scale: int, max_shift_px: float,
            min_separation_px: float, floor: float, valley_max: float, count: int = 8) -> list[Repeat]:
    """Where the goal's contact repeats: local maxima of its autocorrelation over translations
    (``goal`` ``[h, w, C]`` shrunk by ``scale``; the overlap-normalised correlation of
    :func:`search` at no rotation) that reach ``floor`` and are separated from the unshifted
    goal by a valley at or below ``valley_max`` on the straight path between them: the
    structure decorrelates and correlates again. A straight edge or ridge, whose
    autocorrelation falls off monotonically along it, has no repeat along it."""
    vol = search(goal, goal, center_px, scale, np.array([0.0]), max_shift_px)
    peaks = vol.peaks(min_separation_px, count + 1)
    s = vol.max_shift
    out: list[Repeat] = []
    for (_, iv, iu), v in peaks:
        dv, du = iv - s, iu - s
        if math.hypot(du, dv) * scale < min_separation_px or v < floor:
            continue
        n = 2 * max(abs(du), abs(dv))
        path = [vol.scores[0, s + int(round(dv * k / n)), s + int(round(du * k / n))] for k in range(1, n)]
        valley = float(min(path)) if path else float(v)
        if valley <= valley_max:
            out.append(Repeat((float(du * scale), float(dv * scale)), float(v), valley))
    return out[:count]


def warp_into_goal(current: np.ndarray, warp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``current(W x)`` on the goal's pixel grid and its validity ``[H, W]`` (bool)."""
    h, w = current.shape[:2]
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    out = cv2.warpAffine(current, warp, (w, h), flags=flags, borderValue=0)
    valid = cv2.warpAffine(_ones(h, w), warp, (w, h), flags=flags, borderValue=0) > 0.999
    pairs = vector_pairs(current)
    if pairs:  # a vector field: its components turned back into the goal's axes (R^T)
        out = rotate_vectors(out, np.asarray(warp, np.float64)[:2, :2].T, pairs)
    return out, valid


_ONES: dict[tuple[int, int], np.ndarray] = {}


def _ones(h: int, w: int) -> np.ndarray:
    """A read-only ``[h, w]`` float32 array of ones, made once per size."""
    a = _ONES.get((h, w))
    if a is None:
        a = _ONES[(h, w)] = np.ones((h, w), np.float32)
        a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Score:
    """Verification of one pose.

    Attributes:
        ncc: cosine of the goal's and the warped current contact over the overlap, in [-1, 1].
        coverage: fraction of the goal's contact energy inside the overlap, in [0, 1].
        residual: RMS of (goal - gain * warped current) over the overlap (contact-image units).
    """

    ncc: float
    coverage: float
    residual: float


def score(goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int = 1) -> Score:
    """Verification score of ``warp`` (full-resolution pixels) on contact images shrunk by ``scale``."""
    w_s = _scale_warp(warp, scale)
    cur, valid = warp_into_goal(current, w_s)
    g = goal.reshape(*goal.shape[:2], -1)
    c = cur.reshape(*cur.shape[:2], -1)
    e_goal = (g * g).sum(2)
    tot = float(e_goal.sum())
    m = valid[..., None]
    gg = float((g * g * m).sum())
    cc = float((c * c * m).sum())
    gc = float((g * c * m).sum())
    ncc = gc / math.sqrt(gg * cc) if gg > 1e-12 and cc > 1e-12 else 0.0
    gain = gc / cc if cc > 1e-12 else 0.0
    n = max(1.0, float(valid.sum()) * g.shape[2])
    res = math.sqrt(max(0.0, gg - 2 * gain * gc + gain * gain * cc) / n)
    return Score(ncc, float(e_goal[valid].sum()) / tot if tot > 0 else 0.0, res)


def compare(goal: np.ndarray, current: np.ndarray, warps: list[np.ndarray], scale: int = 1) -> list[float]:
    """Scores of several warps on the pixels all of them see (a fair comparison: what enters or
    leaves the view at one pose does not count for or against it). Contact images shrunk by ``scale``."""
    return compare_shared(goal, current, warps, scale)[0]


def compare_shared(goal: np.ndarray, current: np.ndarray, warps: list[np.ndarray],
                   scale: int = 1) -> tuple[list[float], float]:
    """:func:`compare` and the fraction of the goal's contact energy on the shared pixels."""
    g = goal.reshape(*goal.shape[:2], -1)
    outs, valid = [], np.ones(goal.shape[:2], bool)
    for w in warps:
        c, v = warp_into_goal(current, _scale_warp(w, scale))
        outs.append(c.reshape(*c.shape[:2], -1))
        valid &= v
    m = valid[..., None]
    gg = float((g * g * m).sum())
    res = []
    for c in outs:
        cc, gc = float((c * c * m).sum()), float((g * c * m).sum())
        res.append(gc / math.sqrt(gg * cc) if gg > 1e-12 and cc > 1e-12 else 0.0)
    tot = float((g * g).sum())
    return res, (gg / tot if tot > 1e-12 else 0.0)


def compare_with(goal: np.ndarray, current: np.ndarray, best: np.ndarray, rivals: list[np.ndarray],
                 scale: int = 1) -> list[tuple[float, float]]:
    """``compare(goal, current, [best, r], scale)`` for each warp ``r`` in ``rivals``, equal to it
    bit for bit, with the current image warped by ``best`` once (a verdict compares the best with
    ~10 rivals)."""
    g = goal.reshape(*goal.shape[:2], -1)
    g2 = g * g
    cb, vb = warp_into_goal(current, _scale_warp(best, scale))
    cb = cb.reshape(*cb.shape[:2], -1)
    cb2, gcb = cb * cb, g * cb
    out = []
    for w in rivals:
        c, v = warp_into_goal(current, _scale_warp(w, scale))
        c = c.reshape(*c.shape[:2], -1)
        m = (vb & v)[..., None]
        gg = float((g2 * m).sum())
        res = []
        for cc, gc in ((float((cb2 * m).sum()), float((gcb * m).sum())), (float((c * c * m).sum()), float((g * c * m).sum()))):
            res.append(gc / math.sqrt(gg * cc) if gg > 1e-12 and cc > 1e-12 else 0.0)
        out.append((res[0], res[1]))
    return out


def _scale_warp(warp: np.ndarray, scale: int) -> np.ndarray:
    """A full-resolution pixel warp expressed on a grid shrunk by ``scale`` (cell centres)."""
    if scale == 1:
        return warp
    a, inv = _cells(scale)
    return (a @ np.vstack([warp, [0, 0, 1]]) @ inv)[:2]


_CELLS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _cells(scale: int) -> tuple[np.ndarray, np.ndarray]:
    """``(full-resolution pixel -> cell coordinate matrix, its inverse)`` of a grid shrunk by
    ``scale`` (cell coordinate ``q = (p + 0.5) / scale - 0.5``), computed once per scale."""
    got = _CELLS.get(scale)
    if got is None:
        a = np.array([[1 / scale, 0, 0.5 / scale - 0.5], [0, 1 / scale, 0.5 / scale - 0.5], [0, 0, 1]])
        got = _CELLS[scale] = (a, np.linalg.inv(a))
    return got


def refine(goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int = 2, iterations: int = 60,
           eps: float = 1e-6) -> np.ndarray | None:
    """Sub-pixel Euclidean alignment (:class:`GoalAligner`) started at ``warp``; None if it fails.

    ``goal``/``current`` are full-resolution contact images ``[H, W, C]``; the alignment runs on
    them shrunk by ``scale``; the returned warp is in full-resolution pixels.
    """
    return refine_scaled(shrink(goal, scale), shrink(current, scale), warp, scale, iterations, eps)


def refine_scaled(goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int, iterations: int = 60,
                  eps: float = 1e-6, blur: int = 1) -> np.ndarray | None:
    """:func:`refine` on fields ``[h, w(, C)]`` already shrunk by ``scale`` (warps in full-resolution
    pixels): the goal's :class:`GoalAligner` (made once per goal array and ``blur``, :func:`aligner`)
    aligns ``current``. ``blur``: the Gaussian pre-filter's size (odd, as ECC's; larger widens the
    basin of convergence); ``eps`` is kept for the interface (the stop is :data:`STOP_PX`)."""
    return aligner(goal, blur).refine(current, warp, scale, iterations)


STOP_PX = 5e-3  #: an alignment stops when a step moves the field by less than this (cells, rotation at its radius)


class GoalAligner:
    """The goal's side of a Euclidean inverse-compositional Gauss-Newton alignment (Baker & Matthews
    2004) of a field ``[h, w, C]`` at one scale, computed once: its gradients, steepest-descent
    images ``[h*w, C, 3]`` (translation in cells, rotation in rad about the grid's centre) and each
    pixel's Hessian term ``[h*w, 9]``. Each :meth:`align` then costs per iteration one warp of the
    current field (with its validity), a gain, a residual and a 3x3 solve. The gain (per iteration,
    over the pixels the warped current covers) makes it invariant to the current field's contrast,
    like OpenCV's ECC. For a :class:`VectorField` (the gel's slopes) the warped current's vectors are
    turned back into the goal's axes and the rotation's Jacobian holds the turn of the goal's own
    vectors, so the rotation is fitted on the vectors' directions as well as on where they lie."""

    def __init__(self, goal: np.ndarray, blur: int = 1) -> None:
        self.pairs = vector_pairs(goal)
        g = np.ascontiguousarray(goal, dtype=np.float32).view(np.ndarray)
        g = g.reshape(*g.shape[:2], -1)
        self.blur = int(blur)
        g = self._blur(g)
        h, w, ch = self.shape = g.shape
        gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3).reshape(h, w, ch) / 8.0
        gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3).reshape(h, w, ch) / 8.0
        self.center = ((w - 1) / 2.0, (h - 1) / 2.0)
        vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
        jr = gx * (-(vv - self.center[1]))[..., None] + gy * (uu - self.center[0])[..., None]
        for pa, pb in self.pairs:  # d/dtheta of R(theta)^T g: (a, b) -> (b, -a)
            jr[..., pa] += g[..., pb]
            jr[..., pb] -= g[..., pa]
        sd = np.stack([gx, gy, jr], -1).reshape(h * w, ch, 3)
        self.sd = np.ascontiguousarray(sd.reshape(h * w * ch, 3), dtype=np.float32)
        # per pixel, as [k, h*w] float32 rows (a masked sum is then one BLAS product): the Hessian
        # terms [9], the steepest-descent images times the goal [3], the goal's energy
        self.hp_t = np.ascontiguousarray(np.einsum("nci,ncj->ijn", sd, sd).reshape(9, h * w), dtype=np.float32)
        gflat = g.reshape(h * w, ch)
        self.sdg_t = np.ascontiguousarray(np.einsum("nci,nc->in", sd, gflat), dtype=np.float32)
        self.energy = np.ascontiguousarray((gflat * gflat).sum(1), dtype=np.float32)
        self.h_all = self.hp_t.astype(np.float64).sum(1).reshape(3, 3)
        self.sdg_all = self.sdg_t.astype(np.float64).sum(1)
        self.gg_all = float(self.energy.astype(np.float64).sum())
        self.goal = np.ascontiguousarray(gflat, dtype=np.float32)
        for x in (self.sd, self.hp_t, self.sdg_t, self.energy, self.goal):
            _flush(x)
        self.radius = math.hypot(w, h) / 2.0

    def _blur(self, x: np.ndarray) -> np.ndarray:
        if self.blur <= 1:
            return x
        k = self.blur | 1
        return cv2.GaussianBlur(x, (k, k), 0).reshape(x.shape)

    def refine(self, current: np.ndarray, warp: np.ndarray, scale: int, iterations: int = 60,
               stop_px: float = STOP_PX) -> np.ndarray | None:
        """``current`` (``[h, w, C]`` at ``scale``) aligned to the goal from ``warp`` (full-resolution
        ``2x3``); the full-resolution result, or None (too little overlap, no contrast, singular)."""
        a, inv = _cells(scale)
        w3 = self.align(current, a @ np.vstack([np.asarray(warp, np.float64), [0, 0, 1]]) @ inv, iterations, stop_px)
        return None if w3 is None else (inv @ w3 @ a)[:2]

    def align(self, current: np.ndarray, w3: np.ndarray, iterations: int = 60,
              stop_px: float = STOP_PX) -> np.ndarray | None:
        """The ``3x3`` cell warp (goal -> current) aligning ``current`` from ``w3``, or None.

        Returns the iterate of least misfit (``1 - ncc^2`` over the overlap). It stops when a step
        moves the field by less than ``stop_px``, or when :data:`PATIENCE` iterations in a row found
        no better one: warpAffine resolves 1/32 of a cell, so where the fields differ (another press
        depth) the steps end jittering at about that size over a changing overlap instead of shrinking."""
        h, w, ch = self.shape
        cur = np.ascontiguousarray(current, dtype=np.float32).view(np.ndarray).reshape(h, w, -1)
        if cur.shape[2] != ch:
            raise ValueError(f"current field has {cur.shape[2]} channels, the goal {ch}")
        cur = _flush(np.array(self._blur(cur).reshape(h, w) if ch == 1 else self._blur(cur), np.float32))
        ones = _ones(h, w)
        n_all, flags = h * w, cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        gf, sd, cu, cv_ = self.goal.reshape(-1), self.sd, self.center[0], self.center[1]
        hess, n_hess = self.h_all, n_all
        best, best_cost, since = None, math.inf, 0
        for it in range(iterations + 1):
            cw = cv2.warpAffine(cur, w3[:2], (w, h), flags=flags, borderValue=0)
            if self.pairs:  # its vectors turned back into the goal's axes (R^T)
                cw = rotate_vectors(cw, w3[:2, :2].T, self.pairs)
            cw = cw.reshape(-1)
            valid = cv2.warpAffine(ones, w3[:2], (w, h), flags=flags, borderValue=0).reshape(-1) > 0.999
            n = int(np.count_nonzero(valid))
            if n < 0.1 * n_all:
                return best
            if n == n_all:
                cf, gg, sdg = cw, self.gg_all, self.sdg_all
                if n_hess != n_all:
                    hess, n_hess = self.h_all, n_all
            else:
                mf = valid.astype(np.float32)
                cf = (cw.reshape(n_all, ch) * mf[:, None]).reshape(-1) if ch > 1 else cw * mf
                gg, sdg = float(np.dot(self.energy, mf)), (self.sdg_t @ mf).astype(np.float64)
                if abs(n - n_hess) > 0.02 * n_all:  # the overlap changed: its Hessian
                    hess, n_hess = (self.hp_t @ mf).astype(np.float64).reshape(3, 3), n
            cc = float(np.dot(cf, cf))
            if cc <= 1e-12:
                return best
            gc = float(np.dot(gf, cf))  # cf is zero off the overlap
            cost = 1.0 - gc * gc / max(cc * gg, 1e-30)  # 1 - ncc^2 over the overlap
            if cost < best_cost:
                best, best_cost, since = w3, cost, 0
            else:
                since += 1
                if since >= PATIENCE:
                    break
            if it == iterations:
                break
            # b = SD^T r with r = gain * current - goal over the overlap
            bvec = (gc / cc) * (sd.T @ cf).astype(np.float64) - sdg
            dp = _solve3(hess, bvec)
            if dp is None:
                return best
            w3 = w3 @ _inverse_motion(dp, cu, cv_)
            if not np.isfinite(w3).all():
                break
            if math.hypot(dp[0], dp[1]) + abs(dp[2]) * self.radius < stop_px:
                if since == 0:  # converged from the best iterate: its tiny last step is kept
                    best = w3
                break
        return best


PATIENCE = 4  #: iterations without a better misfit after which an alignment stops


def _solve3(hess: np.ndarray, b: np.ndarray) -> tuple[float, float, float] | None:
    """``(hess + 1e-9 trace I)^-1 b`` for the 3x3 Gauss-Newton system by its adjugate (Cramer's
    rule, in Python floats: ``np.linalg.solve``'s call costs ~25 us, a tenth of an iteration at
    the 4-px grid), or None where the regularised matrix is singular."""
    (a, b_, c), (d, e, f), (g, h, i) = hess.tolist()
    r = 1e-9 * max(a + e + i, 1e-12)
    a, e, i = a + r, e + r, i + r
    x, y, z = float(b[0]), float(b[1]), float(b[2])
    c0, c1, c2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * c0 + b_ * c1 + c * c2
    if not (math.isfinite(det) and det != 0.0):
        return None
    inv = 1.0 / det
    return ((c0 * x + (c * h - b_ * i) * y + (b_ * f - c * e) * z) * inv,
            (c1 * x + (a * i - c * g) * y + (c * d - a * f) * z) * inv,
            (c2 * x + (b_ * g - a * h) * y + (a * e - b_ * d) * z) * inv)


def _flush(x: np.ndarray) -> np.ndarray:
    """``x`` (float32, in place) with subnormal values set to 0: products of a field's tiny values
    on flat gel (its gain falls to 0 there) are subnormal, and a CPU sums those ~100x slower."""
    x[np.abs(x) < 1e-30] = 0.0
    return x


def _inverse_motion(dp: np.ndarray, cu: float, cv: float) -> np.ndarray:
    """``inv(M)`` (3x3) of the motion ``M`` = rotation by ``dp[2]`` rad about ``(cu, cv)`` then the
    shift ``(dp[0], dp[1])``, in closed form."""
    c, s = math.cos(dp[2]), math.sin(dp[2])
    tx = cu - c * cu + s * cv + dp[0]
    ty = cv - s * cu - c * cv + dp[1]
    return np.array([[c, s, -(c * tx + s * ty)], [-s, c, s * tx - c * ty], [0.0, 0.0, 1.0]])


_ALIGNERS: dict[tuple[int, int], tuple["weakref.ref[np.ndarray]", GoalAligner]] = {}


def aligner(goal: np.ndarray, blur: int = 1) -> GoalAligner:
    """The :class:`GoalAligner` of a goal field array and ``blur``, made on first use and kept while
    that array lives (a goal's :class:`~tkc.registration.Pyramid` levels live as long as the
    demonstration: every refinement of every estimate reuses them). A new goal (another array)
    gets its own."""
    key = (id(goal), int(blur))
    got = _ALIGNERS.get(key)
    if got is not None and got[0]() is goal and got[1].shape[:2] == goal.shape[:2]:
        return got[1]
    made = GoalAligner(goal, blur)
    try:
        ref = weakref.ref(goal)
    except TypeError:  # not weak-referenceable: not cached
        return made
    for k in [k for k, (r, _) in _ALIGNERS.items() if r() is None]:
        del _ALIGNERS[k]
    _ALIGNERS[key] = (ref, made)
    return made


def information(goal: np.ndarray, center_px: tuple[float, float], scale: int = 2) -> np.ndarray:
    """Gauss-Newton information ``J^T J`` (3x3) of aligning the goal contact, per unit noise variance.

    Parameters: image translation ``(du, dv)`` in full-resolution pixels and rotation in radians
    about ``center_px``. ``J`` = the goal's image gradients times the warp Jacobian, summed over
    channels and pixels (computed on the goal shrunk by ``scale``; gradients per full pixel).
    """
    g = shrink(goal, scale).astype(np.float32)
    g = g.reshape(*g.shape[:2], -1)
    h, w = g.shape[:2]
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / (8.0 * scale)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / (8.0 * scale)
    gx, gy = gx.reshape(h, w, -1), gy.reshape(h, w, -1)
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
    x = (uu + 0.5) * scale - 0.5 - center_px[0]
    y = (vv + 0.5) * scale - 0.5 - center_px[1]
    jr = gx * (-y)[..., None] + gy * x[..., None]
    for a, b in vector_pairs(goal):  # a vector field: turning it also turns its components (d R^T / d theta)
        jr[..., a] += g[..., b]
        jr[..., b] -= g[..., a]
    js = [gx, gy, jr]
    info = np.empty((3, 3))
    for i in range(3):
        for j in range(i, 3):
            info[i, j] = info[j, i] = float((js[i] * js[j]).sum()) * scale * scale  # per full-res pixel
    return info


# ---- vector fields (the gel's slopes): warps turn their components too -----------------------------

class VectorField(np.ndarray):
    """A field ``[H, W, C]`` whose channel ``pairs`` ``(a, b)`` are the ``(u, v)`` components of an
    in-plane vector (the gel's slopes ``(gx, gy)``, the normals' in-plane part). A rigid motion of
    the part moves such a field *and* turns each vector by the motion's rotation (NormalFlow,
    GelSight Mini): :func:`warp_into_goal`, :func:`plan_search`, :func:`information` and
    :class:`GoalAligner` do both; a plain array's channels stay scalars. Slices, reshapes,
    arithmetic and :func:`shrink` keep the pairs."""

    pairs: tuple[tuple[int, int], ...]

    def __new__(cls, a: np.ndarray, pairs: tuple[tuple[int, int], ...]) -> "VectorField":
        obj = np.asarray(a).view(cls)
        obj.pairs = tuple((int(i), int(j)) for i, j in pairs)
        return obj

    def __array_finalize__(self, obj: object) -> None:
        self.pairs = getattr(obj, "pairs", ())


def vector_pairs(x: np.ndarray) -> tuple[tuple[int, int], ...]:
    """The vector channel pairs of a field (``()`` for a plain array, or one whose channels no
    longer hold them, e.g. its energy summed over channels)."""
    pairs = getattr(x, "pairs", ())
    if not pairs or x.ndim != 3 or max(max(p) for p in pairs) >= x.shape[2]:
        return ()
    return pairs


def as_vectors(x: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``x`` with the vector pairs of ``like`` (a field of the same channels), else ``x`` itself."""
    pairs = vector_pairs(like)
    return VectorField(x, pairs) if pairs and x.ndim == 3 and x.shape[2] == like.shape[2] else x


def rotate_vectors(x: np.ndarray, r: np.ndarray, pairs: tuple[tuple[int, int], ...]) -> np.ndarray:
    """``x`` ``[H, W, C]`` with each pair's ``(u, v)`` components multiplied by the ``2x2``
    rotation ``r`` (normalised: a warp's linear part may carry a scale); a new plain array."""
    r = np.asarray(r, np.float64)
    r = r / math.sqrt(max(abs(float(np.linalg.det(r))), 1e-20))
    out = np.array(x, dtype=np.float32, copy=True).view(np.ndarray)
    src = np.asarray(x)
    for a, b in pairs:
        ua, vb = src[..., a], src[..., b]
        out[..., a] = r[0, 0] * ua + r[0, 1] * vb
        out[..., b] = r[1, 0] * ua + r[1, 1] * vb
    return out
