"""Whole-contact pose estimation with verification and ambiguity: the pipeline's registration,
verify and refine stages (tkc.alignment does the image maths).

For a goal (the demonstration) and a current image it

1. searches every rotation within the prior and every shift for the contact images' best
   alignments (coarse, rotation-aware, global), adds any pose the keypoint stage proposes,
2. refines each candidate by direct alignment (ECC), first coarse then at sub-pixel precision,
   and polishes the best at full resolution,
3. verifies the best by the correlation of the warped goal contact with the current one (at
   least ``min_ncc`` and the goal's own chance level + ``chance_margin``),
4. calls it *ambiguous* when a clearly different pose explains the image nearly as well (one
   period along a repeating structure, or anywhere along straight ridges) and the previous
   grasp's view (after the commanded motion, :meth:`ContactEstimator.moved`) does not tell
   them apart, or when the local information matrix leaves a direction unconstrained at the
   precision ``tau`` asks for, and
5. calls it a *partial view* when most of the goal's contact is out of view: a damped step
   toward the most cautious explanation, never a convergence.

Every threshold is relative to what the images themselves show: the correlation floor to the
goal's chance level, the ambiguity margin to the score's own peak sharpness (its drop 1 mm away
in the best-constrained direction); the local precision is the Cramér-Rao bound of the
alignment with the noise level taken from the best pose's residual.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from tkc import alignment as al
from tkc.field import FieldFn, contact_field
from tkc.geometry import SensorCalibration
from tkc.types import Image, Pose2D


@dataclass
class Hypothesis:
    """A candidate object motion.

    Attributes:
        warp: ``2x3`` goal -> current pixel warp (full resolution).
        pose: the same motion in the gripper plane (mm, deg), goal -> current.
        ncc: verification score (see :func:`tkc.alignment.score`).
        coverage: fraction of the goal's contact inside the overlap.
        residual: RMS misfit (normalised contact units).
        source: "registration", "keypoints" or "refined".
    """

    warp: np.ndarray
    pose: Pose2D
    ncc: float = -1.0
    coverage: float = 0.0
    residual: float = math.inf
    source: str = "registration"
    motion: np.ndarray | None = None  #: an eigen-probe's ``(du, dv, dtheta_rad)`` (:func:`eigen_motions`)

    def record(self) -> dict[str, Any]:
        return {"pose": {k: round(v, 4) for k, v in self.pose.as_dict().items()}, "ncc": round(self.ncc, 4),
                "coverage": round(self.coverage, 3), "source": self.source}


@dataclass
class ContactResult:
    """What the contact stages conclude about one current image.

    Attributes:
        best: the verified-best hypothesis (refined), or None when nothing could be scored.
        runner_up: the best clearly different hypothesis, or None.
        verified: the best explains the image (ncc >= ncc_floor and coverage >= min_coverage).
        ambiguous: another pose explains it nearly as well, or a direction is unconstrained.
        unconstrained_dir: ``(x, z)`` unit vector (gripper frame) of the direction the contact does
            not pin down, or None.
        std_mm: ``(along the weakest direction, along the strongest)`` 1-sigma precision, mm.
        reason: one sentence when not verified or ambiguous.
        ncc_floor: the correlation the best needed: ``min_ncc`` or the goal's chance level + margin.
        dismissed: rivals that the previous grasp's view rejected (see ContactEstimator.moved).
        repeat_rivals: rivals at one of the goal's repeats that verify on their own (each makes
            the estimate ambiguous; see ContactEstimator's ``repeats``).
        refined: whether sub-pixel refinement improved the best pose's score.
        translation_free: rivals lie in two independent directions: no translation is constrained.
        partial_view: not verifiable because too little of the goal's contact is in view, but the
            visible part matches: a damped step may bring more of it into view (never a convergence).
        partial_pose: that step's motion (goal -> current, as ``best.pose``): ``PARTIAL_GAIN`` times
            the least-motion pose among the best and the rivals that explain the view nearly as well.
        cautious_pose: when ambiguous between separate poses only (one period of a repeating or
            nearly repeating structure; no direction is unconstrained), the same damped step toward
            the least-motion explanation: it changes the view, which may tell them apart. Never a
            convergence.
        theta_free: the goal's contact is symmetric under rotation about ``symmetry_center_px``
            (goal pixels; a washer, a round peg): x and z are verified, the rotation is not. ``best``
            is then the equivalent pose without rotation (the symmetry centre's motion).
        free_kind: what leaves the pose free: ``period`` (separate explanations), ``repeat`` (a
            repeat of the goal), ``continuum`` (a translation direction), ``rotation`` (theta free),
            ``partial`` (most of the contact out of view) or ``""``.
        eigenvalues: the goal's information along its least-constrained motions (see
            :func:`eigen_motions`; per unit noise variance), weakest first.
    """

    best: Hypothesis | None
    runner_up: Hypothesis | None = None
    verified: bool = False
    ambiguous: bool = False
    unconstrained_dir: tuple[float, float] | None = None
    std_mm: tuple[float, float] | None = None
    reason: str = ""
    refined: bool = False
    candidates: list[Hypothesis] = field(default_factory=list)
    translation_free: bool = False
    partial_view: bool = False
    partial_pose: Pose2D | None = None
    cautious_pose: Pose2D | None = None
    ncc_floor: float = 0.0
    dismissed: int = 0
    repeat_rivals: int = 0
    theta_free: bool = False
    symmetry_center_px: tuple[float, float] | None = None
    free_kind: str = ""
    eigenvalues: tuple[float, ...] = ()

    def record(self) -> dict[str, Any]:
        return {
            "best": self.best.record() if self.best else None,
            "runner_up": self.runner_up.record() if self.runner_up else None,
            "verified": self.verified, "ambiguous": self.ambiguous, "refined": self.refined,
            "unconstrained_dir": None if self.unconstrained_dir is None else [round(v, 3) for v in self.unconstrained_dir],
            "std_mm": None if self.std_mm is None else [round(v, 4) for v in self.std_mm],
            "partial_view": self.partial_view, "ncc_floor": round(self.ncc_floor, 3),
            "cautious_step": None if self.cautious_pose is None else {k: round(v, 4) for k, v in self.cautious_pose.as_dict().items()},
            "dismissed_by_previous_grasp": self.dismissed, "repeat_rivals": self.repeat_rivals,
            "theta_free": self.theta_free, "free": self.free_kind or None,
            "eigenvalues": [float(f"{v:.4g}") for v in self.eigenvalues],
            "symmetry_center_px": None if self.symmetry_center_px is None else [round(v, 2) for v in self.symmetry_center_px],
            "reason": self.reason,
        }


MID = 4  #: pixels per cell of stage 1's refinement
POLISH_ITERATIONS = 20  #: it starts within a fraction of a pixel: few ECC iterations
CHANCE_SURROGATES = 6  #: phase-randomised surrogates of the goal's contact that measure its chance level
PARTIAL_GAIN = 0.5  #: fraction of the most cautious explanation a partial-view step moves
PARTIAL_VIEW_COVERAGE = 0.5  #: with less of the goal's contact in view an estimate is a partial view, never full
PROBES = ((1.0, 0.0), (0.0, 1.0), (0.7071, 0.7071), (0.7071, -0.7071))  #: probe directions (image u, v)
AXIS_DEG = 3.0  #: a free direction within this of an axis is named by the axis
ROTATION_SHARE = 0.7  #: a weak eigen-motion whose rotation part (at the contact's radius) exceeds this is a rotation


def _translation(a: Pose2D, b: Pose2D) -> np.ndarray:
    return np.array([a.x_mm - b.x_mm, a.z_mm - b.z_mm])


def direction_name(d: tuple[float, float]) -> str:
    """``x``, ``z`` (within ``AXIS_DEG`` of the axis) or ``the direction (dx, dz) in (x, z), N deg
    from z`` for a unit vector in the gripper plane."""
    dx, dz = abs(d[0]), abs(d[1])
    if dx >= math.cos(math.radians(AXIS_DEG)):
        return "x"
    if dz >= math.cos(math.radians(AXIS_DEG)):
        return "z"
    off = math.degrees(math.atan2(dx, dz))
    near, deg = ("z", off) if off <= 45 else ("x", 90 - off)
    return f"the direction ({d[0]:+.3f}, {d[1]:+.3f}) in (x, z), {deg:.1f} deg from {near}"


def eigen_motions(info: np.ndarray, radius_px: float, count: int = 2) -> list[np.ndarray]:
    """The ``count`` least-constrained motions of an alignment whose information matrix ``info``
    (3x3 over image translation (du, dv) px and rotation rad about the rotation centre) is given:
    eigenvectors of ``T info T`` with ``T = diag(1, 1, 1 / radius_px)`` (the rotation counted as
    the motion of the contact at its RMS radius), weakest first, each ``(du, dv, dtheta_rad)`` with
    the unit-norm eigenvector (``|(du, dv, radius_px * dtheta)| = 1``)."""
    return eigen_analysis(info, radius_px, count)[1]


def eigen_analysis(info: np.ndarray, radius_px: float, count: int = 2) -> tuple[list[float], list[np.ndarray]]:
    """``(eigenvalues, motions)`` of :func:`eigen_motions`, weakest first."""
    t = np.diag([1.0, 1.0, 1.0 / max(radius_px, 1.0)])
    vals, vecs = np.linalg.eigh(t @ info @ t)
    n = min(count, 3)
    return [float(v) for v in vals[:n]], [t @ vecs[:, i] for i in range(n)]


def motion_warp(motion: np.ndarray, scale_px: float, center_px: tuple[float, float]) -> np.ndarray:
    """``3x3`` image motion of ``scale_px`` times ``motion`` ``(du, dv, dtheta_rad)``: rotation
    about ``center_px`` then translation (goal pixels)."""
    m = np.vstack([al.rotation_warp(math.degrees(scale_px * float(motion[2])), center_px,
                                    (scale_px * float(motion[0]), scale_px * float(motion[1]))), [0.0, 0.0, 1.0]])
    return m


def contact_radius_px(contact: np.ndarray, center_px: tuple[float, float]) -> float:
    """RMS distance of a contact image's energy ``[H, W(, C)]`` from ``center_px``, px."""
    e = contact * contact
    e = e.sum(2) if e.ndim == 3 else e
    v, u = np.mgrid[0:e.shape[0], 0:e.shape[1]]
    r2 = (u - center_px[0]) ** 2 + (v - center_px[1]) ** 2
    tot = float(e.sum())
    return math.sqrt(float((e * r2).sum()) / tot) if tot > 0 else 1.0


def rotation_share(motion: np.ndarray, radius_px: float) -> float:
    """The rotation's part of a unit eigen-motion ``(du, dv, dtheta_rad)``, in [0, 1]."""
    return abs(float(motion[2]) * radius_px) / max(float(np.hypot(np.hypot(motion[0], motion[1]), motion[2] * radius_px)), 1e-12)


def fixed_point(m: np.ndarray) -> tuple[float, float] | None:
    """The fixed point of a ``3x3`` rigid image motion (its centre of rotation), None for a translation."""
    a = np.eye(2) - m[:2, :2]
    if abs(np.linalg.det(a)) < 1e-10:
        return None
    c = np.linalg.solve(a, m[:2, 2])
    return float(c[0]), float(c[1])


class ContactEstimator:
    """Registration + refinement + verification of the contact images.

    Args:
        calibration: the sensor calibration (pixels <-> gripper mm).
        max_rotation_deg: rotation prior; angles searched within +-this.
        theta_step_deg: angle grid of the global search.
        max_shift_mm: largest translation searched.
        coarse_scale: pixels per cell of the global search.
        candidates: how many separated optima of the global search are refined.
        min_separation_mm: two poses closer than this are the same hypothesis.
        ambiguity_margin: a rival pose is a real competitor when its score is within ``margin``
            times the score's drop one ``min_separation_mm`` away in the best-constrained direction
            (the peak's sharpness), both scored on the pixels the two poses share.
        min_ncc, min_coverage: verification floor (correlation, and the goal contact in view).
        precision_mm: the 1-sigma precision a step needs along every direction (from tau);
            a direction with a larger Cramér-Rao bound is unconstrained.
        refine_scale: pixels per cell of the final sub-pixel alignment.
        refine: False skips the ECC refinements (an ablation: the search grid's precision only).
        min_partial_coverage: with less than ``min_coverage`` but at least this fraction of the
            goal's contact in view, a good unrivalled match is ``partial_view`` (a damped step).
        polish: False skips the last full-resolution alignment of the best (stage 3).
        partial_views: False turns partial views off (an ablation: refused or ambiguous instead).
        chance_margin: the correlation floor is at least the goal's chance level
            (:meth:`chance_ncc`, measured once in :meth:`set_goal`) plus this; >= 1 skips it.
        cautious_steps: False never sets ``cautious_pose`` (an ablation: an ambiguity between
            separate poses steps along the constrained directions only, as along a continuum).
        repeats: find where the goal's contact repeats itself (:func:`tkc.alignment.repeats`,
            once in :meth:`set_goal`); the best pose moved by a repeat is then always a rival, and
            one that verifies on its own makes the estimate ambiguous however the scores differ
            (False: an ablation; the score margin alone decides).
        field: ``(image, background) -> [H, W, C]`` the dense field registered (default the contact
            field; :func:`tkc.field.field_of` makes one of any descriptor).
    """

    def __init__(self, calibration: SensorCalibration, max_rotation_deg: float = 10.0, theta_step_deg: float = 2.0,
                 max_shift_mm: float = 9.0, coarse_scale: int = 8, candidates: int = 8, min_separation_mm: float = 1.0,
                 ambiguity_margin: float = 0.05, min_ncc: float = 0.4, min_coverage: float = 0.15,
                 precision_mm: float = 0.08, refine_scale: int = 2, refine: bool = True,
                 min_partial_coverage: float = 0.05, chance_margin: float = 0.1,
                 partial_views: bool = True, polish: bool = True, cautious_steps: bool = True,
                 repeats: bool = True, field: FieldFn | None = None) -> None:
        self.calibration = calibration
        self._field: FieldFn = field or contact_field
        self.max_rotation_deg, self.theta_step_deg = float(max_rotation_deg), float(theta_step_deg)
        self.max_shift_mm, self.coarse_scale = float(max_shift_mm), int(coarse_scale)
        self.candidates, self.min_separation_mm = int(candidates), float(min_separation_mm)
        self.ambiguity_margin, self.min_ncc, self.min_coverage = float(ambiguity_margin), float(min_ncc), float(min_coverage)
        self.precision_mm, self.refine_scale, self.refine = float(precision_mm), int(refine_scale), bool(refine)
        self.min_partial_coverage, self.chance_margin = float(min_partial_coverage), float(chance_margin)
        self.chance, self.partial_views, self.polish = -1.0, bool(partial_views), bool(polish)
        self.cautious_steps, self.use_repeats = bool(cautious_steps), bool(repeats)
        self.repeats: list[al.Repeat] = []  # where the goal's contact repeats itself (set_goal)
        self._last: dict[int, np.ndarray] | None = None  # the last estimate's contact pyramid
        self._history: tuple[dict[int, np.ndarray], Pose2D] | None = None  # (that view, motion since)
        self._background: Image | None = None
        self._goal: dict[int, np.ndarray] = {}
        self._info: np.ndarray | None = None
        self._radius_px = 1.0
        self._eigen: list[np.ndarray] = []
        self._eigenvalues: list[float] = []
        self._plan: al.SearchPlan | None = None

    @property
    def channels(self) -> int:
        """Channels C of the registered field (0 before :meth:`set_goal`)."""
        return int(self._goal[1].shape[-1]) if self._goal else 0

    @property
    def _mm_per_px(self) -> float:
        return float(np.mean(self.calibration.mm_per_px))

    def contact(self, image: Image, background: Image | None = None) -> np.ndarray:
        """The registration field ``[H, W, C]`` of a sensor image (default :func:`tkc.field.contact_field`,
        the normalised contact magnitude), against ``background`` (default: the goal's no-contact frame)."""
        return self._field(image, self._background if background is None else background)

    def set_goal(self, goal: Image, background: Image | None) -> None:
        """Prepare the goal's contact at every scale used (once per task)."""
        self._background = background
        g = self.contact(goal)
        self._goal = {s: al.shrink(g, s) for s in {1, 2, 4, self.coarse_scale, self.refine_scale}}
        self._info = al.information(g, tuple(self.calibration.center_px), scale=2)
        self._radius_px = contact_radius_px(g, tuple(self.calibration.center_px))
        self._eigenvalues, self._eigen = eigen_analysis(self._info, self._radius_px)
        n_th = max(1, int(round(self.max_rotation_deg / self.theta_step_deg)))
        cs = self.coarse_scale  # the global search's goal side, once
        self._plan = al.plan_search(self._goal[cs], tuple(self.calibration.center_px), cs,
                                    np.arange(-n_th, n_th + 1) * self.theta_step_deg, self.max_shift_mm / self._mm_per_px)
        self.chance = self.chance_ncc() if self.chance_margin < 1.0 else -1.0
        self.repeats = []
        if self.use_repeats:  # a lattice or parallel ridges: the goal decorrelates, then matches itself again
            self.repeats = al.repeats(self._goal[MID], tuple(self.calibration.center_px), MID,
                                      self.max_shift_mm / self._mm_per_px, self.min_separation_mm / self._mm_per_px,
                                      floor=self.ncc_floor, valley_max=max(self.chance, 0.0))

    def _hyp(self, warp: np.ndarray, cur: dict[int, np.ndarray], scale: int, source: str) -> Hypothesis:
        s = al.score(self._goal[scale], cur[scale], warp, scale)
        return Hypothesis(warp, al.warp_to_pose(warp, self.calibration), s.ncc, s.coverage, s.residual, source)

    def _distinct(self, a: Hypothesis, b: Hypothesis) -> bool:
        da = math.hypot(a.pose.x_mm - b.pose.x_mm, a.pose.z_mm - b.pose.z_mm)
        return da >= self.min_separation_mm or abs(a.pose.theta_deg - b.pose.theta_deg) >= 3 * self.theta_step_deg

    def chance_ncc(self, surrogates: int = CHANCE_SURROGATES, seed: int = 0) -> float:
        """The best correlation the search and refinement reach between the goal's contact and
        unrelated contact images of the same power spectrum (phase-randomised surrogates of the
        goal's: the same blur, edge energy and orientation statistics, no structure); the maximum
        over ``surrogates``. Edge-dominated contacts (a key, straight ridges) reach far higher
        chance correlations than textured ones."""
        g = self._goal[1]
        rng = np.random.default_rng(seed)
        f = np.fft.rfft2(g, axes=(0, 1))
        best = -1.0
        for _ in range(surrogates):
            phase = np.exp(1j * rng.uniform(0.0, 2 * np.pi, f.shape[:2]))[..., None]
            c = np.fft.irfft2(f * phase, s=g.shape[:2], axes=(0, 1)).astype(np.float32)
            cur = {s: al.shrink(c, s) for s in self._goal}
            hyps = self._candidates(cur, ())
            if hyps:
                best = max(best, self._best(cur, hyps)[0].ncc)
        return best

    @property
    def ncc_floor(self) -> float:
        """The verification floor: ``min_ncc``, raised to the goal's chance level plus ``chance_margin``."""
        return max(self.min_ncc, self.chance + self.chance_margin)

    def estimate(self, image: Image, proposals: Sequence[Pose2D] = (), background: Image | None = None) -> ContactResult:
        """Hypotheses from the global search and ``proposals`` (e.g. the keypoint fit), refined,
        verified and tested for ambiguity. ``background``: a no-contact frame of this grasp, whose
        noise and drift the goal's contact does not share (default: the demonstration's frame)."""
        if not self._goal:
            raise RuntimeError("ContactEstimator.set_goal() must be called before estimate()")
        c = self.contact(image, background)
        cur = {s: al.shrink(c, s) for s in self._goal}
        before, self._history, self._last = self._history, None, cur  # the previous view is used once
        hyps = self._candidates(cur, proposals)
        if not hyps:
            return ContactResult(None, reason="the current image has no contact that overlaps the demonstration's; "
                                              "is the object in the gripper?")
        best, refined, hyps = self._best(cur, hyps)
        if self.refine and self.polish:
            best, polished = self._polish(cur, best)
            refined = refined or polished
            hyps = [best, *hyps[1:]]
        res = ContactResult(best, refined=refined, candidates=hyps, eigenvalues=tuple(self._eigenvalues))
        floor = res.ncc_floor = self.ncc_floor
        if best.ncc < floor or best.coverage < self.min_coverage:
            chance = ""
            if floor > self.min_ncc or 0 <= self.chance and best.ncc < self.chance + self.chance_margin:
                chance = f"; this goal's contact reaches {self.chance:.2f} by chance"
                if best.ncc < self.chance + self.chance_margin:  # the search found only chance
                    chance += (", so the best match is no better than chance: its structure is too faint to tell "
                               "from the sensor's noise, or this is another object")
            res.reason = (f"the contact does not match the demonstration (correlation {best.ncc:.2f}, "
                          f"{100 * best.coverage:.0f}% of the goal's contact in view; needs >= {floor:.2f} and "
                          f">= {100 * self.min_coverage:.0f}%{chance})")
            if self.partial_views and best.ncc >= floor and best.coverage >= self.min_partial_coverage:
                close = self._global_ambiguity(res, cur, hyps, before, probe_rivals=False)
                self._partial_view(res, close, f"only {100 * best.coverage:.0f}% of the goal's contact is in view "
                                               f"(correlation {best.ncc:.2f}; {100 * self.min_coverage:.0f}% are "
                                               f"needed to verify)")
            return res
        res.verified = True
        close = self._global_ambiguity(res, cur, hyps, before)
        if res.theta_free:  # every step and the estimate itself claim no rotation
            self.without_rotation(res)
        if self.partial_views and best.coverage < PARTIAL_VIEW_COVERAGE:
            # most of the goal's contact is out of view: what would tell the explanations apart (or
            # show this one wrong) may be outside it, so the estimate is never trusted as full
            why = (f"{res.reason}, with only {100 * best.coverage:.0f}% of the goal's contact in view" if res.ambiguous
                   else f"only {100 * best.coverage:.0f}% of the goal's contact is in view (a verified estimate needs "
                        f"{100 * PARTIAL_VIEW_COVERAGE:.0f}%)")
            self._partial_view(res, close, why)
            return res
        # separate explanations only, and not a repeat of the goal (a new view cannot tell repeats apart:
        # the step is then along the constrained directions, rotation for a lattice)
        if self.cautious_steps and res.ambiguous and not res.repeat_rivals and all(r.source != "probe" for r in close):
            res.cautious_pose, n = self._least_motion(best, close)
            res.reason += f"; a damped step toward the least-motion of {n} explanations may tell them apart"
        if res.theta_free and not res.ambiguous:
            res.reason = (f"the contact does not constrain the rotation: the demonstration's contact is symmetric under "
                          f"rotation about ({res.symmetry_center_px[0]:.0f}, {res.symmetry_center_px[1]:.0f}) px "
                          f"(a washer, a round part); x and z are verified, theta is free")
        self._local_degeneracy(res)
        return res

    def _least_motion(self, best: Hypothesis, close: list[Hypothesis]) -> tuple[Pose2D, int]:
        """``PARTIAL_GAIN`` times the least-motion pose among the best and its ``close`` rivals that
        verify on their own overlap (the most cautious of the explanations), and how many there are.
        A probe's flatness (an edge leaving the view, straight ridges) says nothing about where
        along it the object is: probes are not explanations."""
        explanations = [best.pose] + [r.pose for r in close if r.source != "probe" and r.ncc >= self.ncc_floor]
        p, k = min(explanations, key=lambda q: q.norm_mm), PARTIAL_GAIN
        return Pose2D(k * p.x_mm, k * p.z_mm, k * p.theta_deg), len(explanations)

    def _candidates(self, cur: dict[int, np.ndarray], proposals: Sequence[Pose2D]) -> list[Hypothesis]:
        """Stage 1: the separated optima of the global search and the proposals, each refined on
        a 4-px grid and scored there, best first; optima whose refinement leaves the rotation
        prior are dropped (e.g. a gear turned by one tooth)."""
        assert self._plan is not None
        vol = self._plan.search(cur[self.coarse_scale])
        peaks = vol.peaks(self.min_separation_mm / self._mm_per_px, self.candidates)
        # optima scoring under half the best cannot win after refinement: not refined (cost)
        starts = [(vol.warp(i), "registration") for i, v in peaks if v >= 0.5 * peaks[0][1]] if peaks else []
        starts += [(al.pose_to_warp(p, self.calibration), "keypoints") for p in proposals]
        hyps: list[Hypothesis] = []
        for w0, src in starts:
            w1 = al.refine_scaled(self._goal[MID], cur[MID], w0, MID, blur=5) if self.refine else None
            h0 = self._hyp(w0, cur, MID, src)
            h1 = self._hyp(w1, cur, MID, src) if w1 is not None else h0
            if abs(h1.pose.theta_deg) > self.max_rotation_deg:
                continue
            hyps.append(h1 if h1.ncc >= h0.ncc else h0)
        return sorted((h for h in hyps if np.isfinite(h.ncc)), key=lambda h: -h.ncc)

    def _best(self, cur: dict[int, np.ndarray], hyps: list[Hypothesis]) -> tuple[Hypothesis, bool, list[Hypothesis]]:
        """Stage 2: the three best distinct hypotheses at sub-pixel precision (each refinement
        kept only if it scores better); ``(best, refined, every hypothesis with the best first)``."""
        rs = self.refine_scale
        top: list[Hypothesis] = []
        for h in hyps:
            if all(self._distinct(h, t) for t in top):
                top.append(h)
            if len(top) == 3:
                break
        final: list[tuple[Hypothesis, bool]] = []
        for h in top:
            h_start = self._hyp(h.warp, cur, rs, h.source)
            w2 = al.refine_scaled(self._goal[rs], cur[rs], h.warp, rs) if self.refine else None
            h2 = self._hyp(w2, cur, rs, "refined") if w2 is not None else h_start
            ok = w2 is not None and h2.ncc >= h_start.ncc and abs(h2.pose.theta_deg) <= self.max_rotation_deg
            final.append((h2, True) if ok else (h_start, False))
        final.sort(key=lambda t: -t[0].ncc)
        best, refined = final[0]
        rest = [h for h, _ in final[1:]] + [h for h in hyps if all(self._distinct(h, t) for t in top)]
        return best, refined, [best, *rest]

    def _partial_view(self, res: ContactResult, close: list[Hypothesis], why: str) -> None:
        """Part of the goal's contact is out of view: ``res`` becomes a partial view whose step is
        ``PARTIAL_GAIN`` times the least-motion pose among the best and its ``close`` rivals (the most
        cautious explanation; it brings more of the contact into view). Never a convergence."""
        best = res.best
        assert best is not None
        res.ambiguous, res.unconstrained_dir, res.translation_free = False, None, False
        # the shared-pixel comparison ignores contact one explanation predicts where the view
        # shows none: only those that verify on their own overlap count
        res.partial_view, res.free_kind = True, "partial"
        res.partial_pose, n = self._least_motion(best, close)
        res.reason = (f"{why}: a damped step toward the "
                      f"{'least-motion of ' + str(n) + ' explanations' if n > 1 else 'estimate'} "
                      f"brings more of it into view")

    def _polish(self, cur: dict[int, np.ndarray], best: Hypothesis) -> tuple[Hypothesis, bool]:
        """Stage 3: the best alone aligned once more at full resolution (kept only if its
        full-resolution score improves); ``(best, polished)``. Its score and coverage are then
        re-measured on the verification grid as before."""
        w = al.refine_scaled(self._goal[1], cur[1], best.warp, 1, iterations=POLISH_ITERATIONS, eps=1e-4)
        if w is None:
            return best, False
        before = al.score(self._goal[1], cur[1], best.warp, 1).ncc
        after = al.score(self._goal[1], cur[1], w, 1).ncc
        if not after > before:
            return best, False
        h = self._hyp(w, cur, self.refine_scale, "refined")
        if abs(h.pose.theta_deg) > self.max_rotation_deg:
            return best, False
        return h, True

    def moved(self, command: Pose2D) -> None:
        """The gripper was moved by ``command`` (the last estimate's) since the last estimate: the
        next estimate may use that view as evidence (:meth:`_told_apart_before`)."""
        self._history = (self._last, command) if self._last is not None else None

    def _told_apart_before(self, best: Hypothesis, rival: Hypothesis, sharp: float,
                           before: tuple[dict[int, np.ndarray], Pose2D]) -> bool:
        """Whether the previous grasp's view, moved by the commanded motion, rejects ``rival``:
        both poses carried back to that view (``command * pose``, refined there by ECC) and
        compared on the pixels both see; a rival that explained that view clearly worse than the
        best (beyond the same margin) is not a competitor. A periodic structure explains both
        views equally well at every period, so it stays ambiguous."""
        view, command = before
        rs = self.refine_scale
        warps = []
        for h in (best, rival):
            w = al.pose_to_warp(command.compose(h.pose), self.calibration)
            w1 = al.refine_scaled(self._goal[rs], view[rs], w, rs) if self.refine else None
            if w1 is not None and al.score(self._goal[rs], view[rs], w1, rs).ncc > al.score(self._goal[rs], view[rs], w, rs).ncc:
                w = w1
            warps.append(w)
        (pb, pr), share = al.compare_shared(self._goal[rs], view[rs], warps, rs)
        return share >= self.min_coverage and pb - pr >= self.ambiguity_margin * max(sharp, 1e-6)

    def _repeat_rivals(self, best: Hypothesis, cur: dict[int, np.ndarray], hyps: list[Hypothesis],
                       min_coverage: float) -> list[Hypothesis]:
        """The best pose moved by each of the goal's repeats (``current(W(x + T)) ~ goal(x)``):
        an existing hypothesis there, or one refined from there by ECC; kept when it verifies on
        its own (correlation >= the floor, coverage >= ``min_coverage``) within the priors."""
        rs, out = self.refine_scale, []
        for r in self.repeats:
            w = best.warp.copy()
            w[:, 2] = best.warp[:, :2] @ np.asarray(r.shift_px) + best.warp[:, 2]
            at = Hypothesis(w, al.warp_to_pose(w, self.calibration), source="repeat")  # the pose only, unscored
            near = [k for k in hyps[1:] if not self._distinct(k, at) and self._distinct(k, best)]
            if near:
                h = max(near, key=lambda k: k.ncc)
            else:
                h = self._hyp(w, cur, rs, "repeat")
                w1 = al.refine_scaled(self._goal[rs], cur[rs], w, rs) if self.refine else None
                h1 = self._hyp(w1, cur, rs, "repeat") if w1 is not None else h
                h = h1 if h1.ncc >= h.ncc else h
            ok = (h.ncc >= self.ncc_floor and h.coverage >= min_coverage and self._distinct(h, best)
                  and abs(h.pose.theta_deg) <= self.max_rotation_deg
                  and math.hypot(h.pose.x_mm, h.pose.z_mm) <= self.max_shift_mm)
            if ok and all(h is not k for k in out):
                out.append(h)
        return out

    def _global_ambiguity(self, res: ContactResult, cur: dict[int, np.ndarray], hyps: list[Hypothesis],
                          before: tuple[dict[int, np.ndarray], Pose2D] | None = None,
                          probe_rivals: bool = True) -> list[Hypothesis]:
        """Rivals scored against the best on the pixels both see: the other optima (one period
        away) and the best moved by ``min_separation_mm`` along 4 directions (anything along
        straight ridges or a featureless relief). A rival within ``ambiguity_margin`` of the
        score's sharpness (its largest drop among the probes) makes ``res`` ambiguous, unless
        ``before`` (the previous view and the motion since) tells it apart; ``probe_rivals=False``
        ignores the probes as rivals. The best moved by one of the goal's repeats is close
        whenever it verifies on its own: where the goal matches itself, a score difference
        between the two is the sensor's position-dependent appearance, not evidence, and the
        previous view has the same repeat. Returns the rivals that stay close."""
        best = res.best
        assert best is not None
        rs, step = self.refine_scale, self.min_separation_mm / self._mm_per_px
        probes = []
        for du, dv in PROBES:
            w = best.warp + np.array([[0.0, 0.0, du * step], [0.0, 0.0, dv * step]])
            probes.append(Hypothesis(w, al.warp_to_pose(w, self.calibration), source="probe"))
        center = tuple(self.calibration.center_px)
        for e in self._eigen:  # the least-constrained motions of the goal, any direction, and rotation
            for sign in (1.0, -1.0):  # goal(M x) ~ goal(x)  =>  current(W M x) ~ goal(x)
                w = (np.vstack([best.warp, [0.0, 0.0, 1.0]]) @ motion_warp(sign * e, step, center))[:2]
                probes.append(Hypothesis(w, al.warp_to_pose(w, self.calibration), source="probe", motion=sign * e))
        reps = self._repeat_rivals(best, cur, hyps, min(self.min_coverage, best.coverage)) if self.repeats else []
        res.repeat_rivals = len(reps)
        rivals = [h for h in hyps[1:] if self._distinct(h, best) and all(h is not k for k in reps)] + reps + probes
        pairs = [(r, *sc) for r, sc in zip(rivals, al.compare_with(self._goal[rs], cur[rs], best.warp, [r.warp for r in rivals], rs))]
        sharp = max((sb - sr for r, sb, sr in pairs if r.source == "probe"), default=0.0)
        repeat = {id(k) for k in reps}
        close = [(r, sr, sb) for r, sb, sr in pairs
                 if id(r) in repeat or (sb - sr < self.ambiguity_margin * max(sharp, 1e-6)
                                        and (probe_rivals or r.source != "probe"))]
        if before is not None and close:  # the previous grasp may already tell them apart (not a repeat)
            kept = [t for t in close if id(t[0]) in repeat or not self._told_apart_before(best, t[0], sharp, before)]
            res.dismissed += len(close) - len(kept)
            close = kept
        close = self._rotation_free(res, close, step)
        if not close:
            res.runner_up = next((h for h in hyps[1:] if self._distinct(h, best)), None)
            return []
        # a continuum (a close probe: straight ridges) is named before a period: it leaves a direction free
        runner, s_r, s_best = max(close, key=lambda t: (t[0].source == "probe", t[1]))
        res.runner_up = Hypothesis(runner.warp, runner.pose, s_r, source=runner.source)
        d = _translation(runner.pose, best.pose)
        n = float(np.linalg.norm(d))
        res.ambiguous = True
        res.unconstrained_dir = (float(d[0] / n), float(d[1] / n)) if n > 1e-9 else None
        for r, _, _ in close:  # rivals in two independent directions: no translation is constrained
            e = _translation(r.pose, best.pose)
            ne = float(np.linalg.norm(e))
            if n > 1e-9 and ne > 1e-9 and abs(d[0] * e[1] - d[1] * e[0]) / (n * ne) > 0.5:
                res.translation_free = True
        where = ("x or z" if res.translation_free else direction_name(res.unconstrained_dir)
                 if res.unconstrained_dir else "rotation")
        res.free_kind = "repeat" if id(runner) in repeat else "continuum" if runner.source == "probe" else "period"
        if id(runner) in repeat:
            along = direction_name(res.unconstrained_dir) if res.unconstrained_dir else "the image plane"
            res.reason = (f"the contact fixes the pose only up to its period: the demonstration's contact repeats "
                          f"itself {n:.2f} mm away along {along} (a lattice or parallel ridges) and the pose there also "
                          f"explains the image (correlation {s_r:.3f} vs {s_best:.3f}; between repeats a score "
                          f"difference is the sensor's appearance, not evidence); if the grasp is known to be within "
                          f"{n / 2:.1f} mm, set pipeline.max_shift_mm below that")
            return [r for r, _, _ in close]
        kind = "along straight ridges or a featureless relief" if runner.source == "probe" else "one period of a repeating structure"
        res.reason = (f"the contact does not constrain {where}: a pose {n:.2f} mm away explains the image nearly as "
                      f"well (correlation {s_r:.3f} vs {s_best:.3f}; {kind})")
        return [r for r, _, _ in close]

    def _rotation_free(self, res: ContactResult, close: list[tuple[Hypothesis, float, float]],
                       step: float) -> list[tuple[Hypothesis, float, float]]:
        """A close eigen-probe that is mostly a rotation (the goal's contact is symmetric under
        rotation about a point: a washer, a round peg) sets ``res.theta_free`` and the symmetry
        centre; the rivals that are the best turned about that centre (the centre lands where the
        best puts it) are the same explanation of x and z and leave ``close``. Returns what stays."""
        rot = [t for t in close if t[0].motion is not None and rotation_share(t[0].motion, self._radius_px) >= ROTATION_SHARE]
        if not rot:
            return close
        c = fixed_point(motion_warp(rot[0][0].motion, step, tuple(self.calibration.center_px)))
        if c is None:
            return close
        assert res.best is not None
        res.theta_free, res.symmetry_center_px, res.free_kind = True, c, "rotation"
        at = res.best.warp @ np.array([c[0], c[1], 1.0])
        tol = 0.5 * self.min_separation_mm / self._mm_per_px
        turned = {id(t[0]) for t in rot}
        return [t for t in close if id(t[0]) not in turned and (t[0].source == "probe" or
                float(np.hypot(*(t[0].warp @ np.array([c[0], c[1], 1.0]) - at))) >= tol)]

    def without_rotation(self, res: ContactResult) -> None:
        """``res.best`` replaced by the equivalent pose without rotation (theta free: the
        symmetry centre's motion; the rotation is not claimed)."""
        assert res.best is not None and res.symmetry_center_px is not None
        b = res.best
        turn = np.vstack([al.rotation_warp(-al.warp_angle_deg(b.warp), res.symmetry_center_px), [0.0, 0.0, 1.0]])
        w = (np.vstack([b.warp, [0.0, 0.0, 1.0]]) @ turn)[:2]
        res.best = Hypothesis(w, al.warp_to_pose(w, self.calibration), b.ncc, b.coverage, b.residual, b.source)
        res.candidates = [res.best, *res.candidates[1:]]

    def _local_degeneracy(self, res: ContactResult) -> None:
        """The Cramér-Rao bound of the alignment (best pose's residual as noise): a direction
        constrained worse than ``precision_mm`` makes ``res`` ambiguous."""
        assert res.best is not None
        std = self._local_std(res.best, conditional=res.theta_free)
        if std is None:
            return
        weak_std, strong_std, weak_dir = std
        res.std_mm = (weak_std, strong_std)
        if weak_std > self.precision_mm and not res.ambiguous:
            res.ambiguous, res.free_kind = True, "continuum"
            res.unconstrained_dir = weak_dir
            res.reason = (f"the contact does not constrain {direction_name(weak_dir)}: the image is nearly invariant "
                          f"along it (precision {weak_std:.2f} mm > {self.precision_mm:.2f} mm needed; straight "
                          f"ridges or a featureless relief)")

    def _local_std(self, best: Hypothesis, conditional: bool = False) -> tuple[float, float, tuple[float, float]] | None:
        """1-sigma translation precision (weakest, strongest, weakest direction in (x, z));
        ``conditional``: with the rotation held fixed (theta free: x, z of the symmetry centre)."""
        if self._info is None or not math.isfinite(best.residual):
            return None
        info = self._info * max(best.coverage, 1e-3) / max(best.residual, 1e-6) ** 2
        try:
            cov = np.linalg.inv(info + np.eye(3) * 1e-12)
        except np.linalg.LinAlgError:
            return None
        if conditional:
            cov = np.linalg.inv(info[:2, :2] + np.eye(2) * 1e-12)
        t = cov[:2, :2] * self._mm_per_px ** 2  # marginal translation covariance, mm^2 (image axes)
        vals, vecs = np.linalg.eigh(t)
        axes = np.asarray(self.calibration.axes, float)
        d = axes @ vecs[:, 1]
        d = d / max(float(np.linalg.norm(d)), 1e-12)
        return math.sqrt(max(vals[1], 0.0)), math.sqrt(max(vals[0], 0.0)), (float(d[0]), float(d[1]))
