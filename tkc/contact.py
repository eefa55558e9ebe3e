"""Whole-contact pose estimation: the registration stages run in order on the descriptor's dense
field (:mod:`tkc.field`), each a plugin (:mod:`tkc.interfaces`; frames: :mod:`tkc.registration`).

For a goal (the demonstration) and a current image :class:`ContactEstimator`

1. **search** (``search=grid``): the separated global optima over x, z and theta within the prior,
   plus any pose the keypoint stage proposes;
2. **refine** (``refiner=direct``): each candidate aligned on a 4-px grid, the three best at
   sub-pixel precision, the best polished at full resolution (each refinement kept only where
   the score improves);
3. **verify** (``verifier=rivals``): the verdict -- verified, ambiguous (a period, a continuum
   along a direction, a repeat), theta free (a rotationally symmetric contact), a partial view, or
   refused -- with its evidence and one sentence.

What depends on the goal only is prepared once (:meth:`ContactEstimator.set_goal`) and held here,
with the previous view (:meth:`ContactEstimator.moved`); the stages keep no state. What each stage
returns is checked where it arrives (:mod:`tkc.contracts`): a wrong type or shape ends the run
naming the plugin; a non-finite warp or pose, or a hypothesis outside the prior, refuses the estimate.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from tkc import alignment as al
from tkc import contracts, registry
from tkc.field import FieldFn, contact_field
from tkc.geometry import SensorCalibration
from tkc.interfaces import GlobalSearch, Refiner, Verifier
from tkc.registration import (ContactResult, Hypothesis, PreviousView, Pyramid, Registered, RegistrationContext,
                              distinct, scored)
from tkc.types import Image, Pose2D

__all__ = ["ContactEstimator", "ContactResult", "Hypothesis", "default_stages", "POLISH_ITERATIONS"]

POLISH_ITERATIONS = 20  #: it starts within a fraction of a pixel: few iterations


def default_stages() -> tuple[GlobalSearch, Refiner, Verifier]:
    """The default ``search``, ``refiner`` and ``verifier`` plugins, built through the registry."""
    return (registry.build("search", {"name": "grid"}), registry.build("refiner", {"name": "direct"}),
            registry.build("verifier", {"name": "rivals"}))


class ContactEstimator:
    """The registration stages in order, with the goal's preparation.

    Args:
        calibration: the sensor calibration (pixels <-> gripper mm).
        context: the prior and thresholds (default :class:`~tkc.registration.RegistrationContext`);
            ``options`` (its field names: ``max_rotation_deg=``, ``repeats=``, ...) replace keys of it.
        search, refiner, verifier: the stage plugins (default :func:`default_stages`).
        field: ``(image, background) -> [H, W, C]`` the dense field registered (default the contact
            field; :func:`tkc.field.field_of` makes one of any descriptor).
    """

    def __init__(self, calibration: SensorCalibration, context: RegistrationContext | None = None, *,
                 search: GlobalSearch | None = None, refiner: Refiner | None = None,
                 verifier: Verifier | None = None, field: FieldFn | None = None, **options: Any) -> None:
        ctx = context or RegistrationContext(calibration=calibration)
        self.context = replace(ctx, calibration=calibration, **options)
        if search is None or refiner is None or verifier is None:
            d = default_stages()
            search, refiner, verifier = search or d[0], refiner or d[1], verifier or d[2]
        self.search, self.refiner, self.verifier = search, refiner, verifier
        self._field: FieldFn = field or contact_field
        self._background: Image | None = None
        self._goal: Pyramid | None = None
        self._plan: Any = None
        self.evidence: Any = None  #: the verifier's goal evidence (:meth:`Verifier.prepare`)
        self._last: Pyramid | None = None  # the last estimate's field
        self._history: PreviousView | None = None  # (that view, motion since)

    @property
    def calibration(self) -> SensorCalibration:
        return self.context.calibration

    @property
    def channels(self) -> int:
        """Channels C of the registered field (0 before :meth:`set_goal`)."""
        return self._goal.channels if self._goal is not None else 0

    @property
    def chance(self) -> float:
        """The goal's chance correlation (the verifier's evidence; -1 when not measured)."""
        return float(getattr(self.evidence, "chance", -1.0))

    @property
    def ncc_floor(self) -> float:
        """The verification floor: ``min_ncc``, raised to the goal's chance level plus ``chance_margin``."""
        return float(getattr(self.evidence, "floor", max(self.context.min_ncc, self.chance + self.context.chance_margin)))

    @property
    def repeats(self) -> list[al.Repeat]:
        """Where the goal's contact repeats itself (the verifier's evidence)."""
        return list(getattr(self.evidence, "repeats", ()))

    @property
    def _refiner(self) -> Refiner | None:
        return _CheckedRefiner(self.refiner) if self.context.refine else None

    def contact(self, image: Image, background: Image | None = None) -> np.ndarray:
        """The registration field ``[H, W, C]`` of a sensor image against ``background`` (default:
        the goal's no-contact frame)."""
        return self._field(image, self._background if background is None else background)

    def set_goal(self, goal: Image, background: Image | None) -> None:
        """Prepare the goal for every stage (once per task)."""
        self._background = background
        self._goal = Pyramid(self.contact(goal))
        self._plan = self.search.prepare(self._goal, self.context)
        self.evidence = self.verifier.prepare(self._goal, self.context, self._register)
        self._last, self._history = None, None

    # ---- search + refine ---------------------------------------------------------------------------
    def _hyp(self, warp: np.ndarray, cur: Pyramid, scale: int, source: str) -> Hypothesis:
        assert self._goal is not None
        return scored(self._goal, cur, warp, scale, source, self.calibration)

    def _register(self, cur: Pyramid, proposals: Sequence[Pose2D] = ()) -> Hypothesis | None:
        """The refined best hypothesis of the search and ``proposals`` (no polish), or None."""
        hyps = self._candidates(cur, proposals)
        return self._best(cur, hyps)[0] if hyps else None

    def _candidates(self, cur: Pyramid, proposals: Sequence[Pose2D]) -> list[Hypothesis]:
        """The search's optima and the proposals, each refined on the mid grid and scored there,
        best first. A hypothesis whose refinement turns it past the rotation prior (a gear turned by
        one tooth) is dropped: on the prior's border it is no explanation of its own, only the slope
        toward one outside. When that leaves none (a washer, whose rotation is free), the unrefined
        ones are kept instead of refusing the image as showing no contact."""
        assert self._goal is not None
        ctx, m, ref = self.context, self.context.mid_scale, self._refiner
        starts = [(w, "registration") for w in contracts.search_warps(self.search, self.search.propose(self._plan, cur, ctx), ctx)]
        starts += [(al.pose_to_warp(p, self.calibration), "keypoints") for p in proposals]
        hyps: list[Hypothesis] = []
        turned: list[Hypothesis] = []  # unrefined, their refinement left the prior
        for w0, src in starts:
            w1 = ref.refine(self._goal[m], cur[m], w0, m, blur=5) if ref is not None else None
            h0 = self._hyp(w0, cur, m, src)
            h1 = self._hyp(w1, cur, m, src) if w1 is not None else h0
            if abs(h1.pose.theta_deg) > ctx.max_rotation_deg:
                if abs(h0.pose.theta_deg) <= ctx.max_rotation_deg:
                    turned.append(h0)
                continue
            hyps.append(h1 if h1.ncc >= h0.ncc else h0)
        return sorted((h for h in (hyps or turned) if np.isfinite(h.ncc)), key=lambda h: -h.ncc)

    def _best(self, cur: Pyramid, hyps: list[Hypothesis]) -> tuple[Hypothesis, bool, list[Hypothesis]]:
        """The three best distinct hypotheses at sub-pixel precision (each refinement kept only if
        it scores better); ``(best, refined, every hypothesis with the best first)``."""
        assert self._goal is not None
        ctx, rs, ref = self.context, self.context.refine_scale, self._refiner
        top: list[Hypothesis] = []
        for h in hyps:
            if all(distinct(h, t, ctx) for t in top):
                top.append(h)
            if len(top) == 3:
                break
        final: list[tuple[Hypothesis, bool]] = []
        for h in top:
            h_start = self._hyp(h.warp, cur, rs, h.source)
            w2 = ref.refine(self._goal[rs], cur[rs], h.warp, rs) if ref is not None else None
            h2 = self._hyp(w2, cur, rs, "refined") if w2 is not None else h_start
            ok = w2 is not None and h2.ncc >= h_start.ncc and abs(h2.pose.theta_deg) <= ctx.max_rotation_deg
            final.append((h2, True) if ok else (h_start, False))
        final.sort(key=lambda t: -t[0].ncc)
        best, refined = final[0]
        rest = [h for h, _ in final[1:]] + [h for h in hyps if all(distinct(h, t, ctx) for t in top)]
        return best, refined, [best, *rest]

    def _polish(self, cur: Pyramid, best: Hypothesis) -> tuple[Hypothesis, bool]:
        """The best alone aligned once more at full resolution (kept only if its full-resolution
        score improves); ``(best, polished)``, re-scored on the verification grid."""
        assert self._goal is not None and self._refiner is not None
        w = self._refiner.refine(self._goal[1], cur[1], best.warp, 1, iterations=POLISH_ITERATIONS, eps=1e-4)
        if w is None:
            return best, False
        before = al.score(self._goal[1], cur[1], best.warp, 1).ncc
        after = al.score(self._goal[1], cur[1], w, 1).ncc
        if not after > before:
            return best, False
        h = self._hyp(w, cur, self.context.refine_scale, "refined")
        if abs(h.pose.theta_deg) > self.context.max_rotation_deg:
            return best, False
        return h, True

    # ---- one estimate --------------------------------------------------------------------------------
    def estimate(self, image: Image, proposals: Sequence[Pose2D] = (), background: Image | None = None) -> ContactResult:
        """Hypotheses from the search and ``proposals`` (e.g. the keypoint fit), refined, then the
        verifier's verdict. ``background``: a no-contact frame of this grasp, whose noise and drift
        the goal's contact does not share (default: the demonstration's frame)."""
        if self._goal is None:
            raise RuntimeError("ContactEstimator.set_goal() must be called before estimate()")
        cur = Pyramid(self.contact(image, background))
        before, self._history, self._last = self._history, None, cur  # the previous view is used once
        try:
            return self._estimate(cur, proposals, before)
        except contracts.StageRefused as e:  # a stage returned NaN or a pose outside the prior: nothing moves
            return ContactResult(None, reason=e.refusal())

    def _estimate(self, cur: Pyramid, proposals: Sequence[Pose2D], before: PreviousView | None) -> ContactResult:
        assert self._goal is not None
        hyps = self._candidates(cur, proposals)
        if not hyps:
            return ContactResult(None, reason="the current image has no contact that overlaps the demonstration's; "
                                              "is the object in the gripper?")
        best, refined, hyps = self._best(cur, hyps)
        if self.context.refine and self.context.polish:
            best, polished = self._polish(cur, best)
            refined = refined or polished
            hyps = [best, *hyps[1:]]
        case = Registered(self._goal, cur, best, hyps, refined, before)
        return contracts.verdict(self.verifier, self.verifier.judge(self.evidence, case, self.context, self._refiner),
                                 case, self.context)

    def moved(self, command: Pose2D) -> None:
        """The gripper was moved by ``command`` (the last estimate's) since the last estimate: the
        next estimate may use that view as evidence."""
        self._history = PreviousView(self._last, command) if self._last is not None else None


class _CheckedRefiner(Refiner):
    """The refiner plugin with each result checked where it arrives (:func:`tkc.contracts.refined_warp`);
    the calls are passed on as they are."""

    def __init__(self, inner: Refiner) -> None:
        self.inner, self.name = inner, inner.name

    def refine(self, goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int, *args: Any,
               **options: Any) -> np.ndarray | None:
        return contracts.refined_warp(self.inner, self.inner.refine(goal, current, warp, scale, *args, **options))
