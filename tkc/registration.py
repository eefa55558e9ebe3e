"""The values the registration stages exchange (:mod:`tkc.interfaces`: ``GlobalSearch``,
``Refiner``, ``Verifier``): a field pyramid, the prior and thresholds of one pipeline, the
hypotheses, and the verdict.

Frames: a *warp* is a ``2x3`` matrix in full-resolution **goal -> current** pixels
(``current(W x) ~ goal(x)``, ``x = (u, v, 1)``), whatever scale a stage works at; a *pose* is
the same motion in the gripper plane (:func:`tkc.alignment.warp_to_pose`: mm, deg).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tkc import alignment as al
from tkc.geometry import SensorCalibration
from tkc.types import Pose2D


class Pyramid:
    """A dense field ``[H, W, C]`` and its block-averaged versions (:func:`tkc.alignment.shrink`),
    each computed once on first use: ``pyr[s]`` is the field at ``s`` pixels per cell."""

    def __init__(self, full: np.ndarray) -> None:
        self._levels: dict[int, np.ndarray] = {1: np.asanyarray(full)}  # a VectorField stays one

    def __getitem__(self, scale: int) -> np.ndarray:
        s = int(scale)
        if s not in self._levels:
            self._levels[s] = al.shrink(self._levels[1], s)
        return self._levels[s]

    @property
    def full(self) -> np.ndarray:
        """The full-resolution field ``[H, W, C]``."""
        return self._levels[1]

    @property
    def channels(self) -> int:
        f = self._levels[1]
        return int(f.shape[-1]) if f.ndim == 3 else 1


@dataclass(frozen=True)
class RegistrationContext:
    """The prior and thresholds one pipeline gives every registration stage (the ``pipeline``
    config node; :class:`tkc.pipeline.PipelineSettings` documents each), and the sensor's
    calibration. A value: stages read it, never keep state in it."""

    calibration: SensorCalibration = field(default_factory=SensorCalibration)
    max_rotation_deg: float = 10.0
    theta_step_deg: float = 2.0
    max_shift_mm: float = 9.0
    candidates: int = 8
    min_separation_mm: float = 1.0
    ambiguity_margin: float = 0.05
    min_ncc: float = 0.4
    min_coverage: float = 0.15
    precision_mm: float = 0.08
    min_partial_coverage: float = 0.05
    chance_margin: float = 0.1
    partial_views: bool = True
    cautious_steps: bool = True
    repeats: bool = True
    refine: bool = True
    polish: bool = True
    coarse_scale: int = 8  #: pixels per cell of the global search
    mid_scale: int = 4  #: pixels per cell of the candidates' first refinement and the goal's repeats
    refine_scale: int = 2  #: pixels per cell of the sub-pixel alignment and the verdict's scores

    @property
    def center_px(self) -> tuple[float, float]:
        """The rotation centre (the sensor's centre), full-resolution pixels ``(u, v)``."""
        return (float(self.calibration.center_px[0]), float(self.calibration.center_px[1]))

    @property
    def mm_per_px(self) -> float:
        return float(np.mean(self.calibration.mm_per_px))

    @property
    def max_shift_px(self) -> float:
        return self.max_shift_mm / self.mm_per_px

    @property
    def min_separation_px(self) -> float:
        return self.min_separation_mm / self.mm_per_px

    @classmethod
    def of(cls, calibration: SensorCalibration, settings: Any, **extra: Any) -> "RegistrationContext":
        """The context of a ``pipeline`` node (any object with these attributes; missing ones keep
        their defaults) and ``extra`` keys."""
        keys = {f for f in cls.__dataclass_fields__ if f != "calibration"}
        vals = {k: getattr(settings, k) for k in keys if hasattr(settings, k)}
        return cls(calibration=calibration, **{**vals, **extra})


@dataclass
class Hypothesis:
    """A candidate object motion.

    Attributes:
        warp: ``2x3`` goal -> current pixel warp (full resolution).
        pose: the same motion in the gripper plane (mm, deg), goal -> current.
        ncc: verification score (see :func:`tkc.alignment.score`).
        coverage: fraction of the goal's contact inside the overlap.
        residual: RMS misfit (normalised contact units).
        source: "registration", "keypoints", "refined", "repeat" or "probe".
        motion: an eigen-probe's ``(du, dv, dtheta_rad)``, or None.
    """

    warp: np.ndarray
    pose: Pose2D
    ncc: float = -1.0
    coverage: float = 0.0
    residual: float = math.inf
    source: str = "registration"
    motion: np.ndarray | None = None

    def record(self) -> dict[str, Any]:
        return {"pose": {k: round(v, 4) for k, v in self.pose.as_dict().items()}, "ncc": round(self.ncc, 4),
                "coverage": round(self.coverage, 3), "source": self.source}


def scored(goal: Pyramid, current: Pyramid, warp: np.ndarray, scale: int, source: str,
           calibration: SensorCalibration) -> Hypothesis:
    """``warp`` as a hypothesis scored on the fields at ``scale`` (:func:`tkc.alignment.score`)."""
    s = al.score(goal[scale], current[scale], warp, scale)
    return Hypothesis(warp, al.warp_to_pose(warp, calibration), s.ncc, s.coverage, s.residual, source)


def distinct(a: Hypothesis, b: Hypothesis, context: RegistrationContext) -> bool:
    """Two hypotheses are different explanations: ``min_separation_mm`` apart, or three angle steps."""
    da = math.hypot(a.pose.x_mm - b.pose.x_mm, a.pose.z_mm - b.pose.z_mm)
    return da >= context.min_separation_mm or abs(a.pose.theta_deg - b.pose.theta_deg) >= 3 * context.theta_step_deg


@dataclass(frozen=True)
class PreviousView:
    """The previous estimate's current field and the gripper motion commanded since (goal -> current pose)."""

    view: Pyramid
    command: Pose2D


@dataclass
class Registered:
    """What the verifier judges: the fields, the refined best hypothesis and every other one (best
    first), and the previous view when the gripper moved since (else None)."""

    goal: Pyramid
    current: Pyramid
    best: Hypothesis
    candidates: list[Hypothesis]
    refined: bool = False
    previous: PreviousView | None = None


@dataclass
class ContactResult:
    """The verdict on one current image (what the registration stages conclude).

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
        dismissed: rivals that the previous grasp's view rejected.
        repeat_rivals: rivals at one of the goal's repeats that verify on their own.
        refined: whether sub-pixel refinement improved the best pose's score.
        translation_free: rivals lie in two independent directions: no translation is constrained.
        partial_view: not verifiable because too little of the goal's contact is in view, but the
            visible part matches: a damped step may bring more of it into view (never a convergence).
        partial_pose: that step's motion (goal -> current, as ``best.pose``).
        cautious_pose: when ambiguous between separate poses only, a damped step toward the
            least-motion explanation (never a convergence).
        theta_free: the goal's contact is symmetric under rotation about ``symmetry_center_px``
            (goal pixels; a washer, a round peg), or under a turn by ``symmetry_turn_deg`` about it
            (a gear seen whole; 0: every turn): x and z are verified, the rotation is not. ``best``
            is then the equivalent pose without rotation (the symmetry centre's motion).
        free_kind: what leaves the pose free: ``period``, ``repeat``, ``continuum``, ``rotation``,
            ``partial`` or ``""``.
        eigenvalues: the goal's information along its least-constrained motions, weakest first.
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
    symmetry_turn_deg: float = 0.0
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
            "symmetry_turn_deg": round(self.symmetry_turn_deg, 2) or None,
            "reason": self.reason,
        }

