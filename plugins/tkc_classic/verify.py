"""The default verifier (``verifier=rivals``): the best pose must explain the image (correlation
at least the floor and the goal's chance level + margin, enough of the goal's contact in view) and
beat every rival explanation on the pixels both see -- the search's other optima (one period
away), the goal's repeats, and probes along the goal's least-constrained motions in (x, z, theta)
(any direction, and rotation). A rotationally symmetric contact leaves theta free; a direction
whose Cramér-Rao bound exceeds the precision tau asks for leaves that direction free.

Every threshold is relative to what the images themselves show: the correlation floor to the
goal's chance level (phase-randomised surrogates of its contact), the ambiguity margin to the
score's own peak sharpness, the local precision to the best pose's residual.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tkc import alignment as al
from tkc.interfaces import Refiner, RegisterFn, Verifier
from tkc.registration import (ContactResult, Hypothesis, PreviousView, Pyramid, Registered, RegistrationContext,
                              distinct, scored)
from tkc.types import Pose2D

CHANCE_SURROGATES = 6  #: phase-randomised surrogates of the goal's contact that measure its chance level
PARTIAL_GAIN = 0.5  #: fraction of the most cautious explanation a partial-view step moves
PARTIAL_VIEW_COVERAGE = 0.5  #: with less of the goal's contact in view an estimate is a partial view, never full
PROBES = ((1.0, 0.0), (0.0, 1.0), (0.7071, 0.7071), (0.7071, -0.7071))  #: probe directions (image u, v)
AXIS_DEG = 3.0  #: a free direction within this of an axis is named by the axis
ROTATION_SHARE = 0.7  #: a weak eigen-motion whose rotation part (at the contact's radius) exceeds this is a rotation
TURN_DROP = 0.15  #: a turn of the goal that matches it again must follow a correlation this much lower in between


# ---- the geometry of the evidence ------------------------------------------------------------------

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
    return np.vstack([al.rotation_warp(math.degrees(scale_px * float(motion[2])), center_px,
                                       (scale_px * float(motion[0]), scale_px * float(motion[1]))), [0.0, 0.0, 1.0]])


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


@dataclass(frozen=True)
class GoalEvidence:
    """What the goal's contact shows about itself (:meth:`RivalsVerifier.prepare`).

    Attributes:
        info: ``3x3`` information matrix of the alignment over (du, dv) px and theta rad.
        radius_px: RMS radius of the contact's energy about the rotation centre.
        eigenvalues, eigen: its least-constrained motions (:func:`eigen_analysis`), weakest first.
        chance: the best correlation reached on surrogates of the goal's contact (-1: not measured).
        floor: the verification floor, ``max(min_ncc, chance + chance_margin)``.
        repeats: translations under which the goal's contact repeats itself.
        turns: ``3x3`` self-motions under which it repeats turned (:func:`turn_repeats`: a gear's
            teeth, a regular polygon), each with its angle in degrees.
    """

    info: np.ndarray
    radius_px: float
    eigenvalues: tuple[float, ...]
    eigen: tuple[np.ndarray, ...]
    chance: float
    floor: float
    repeats: tuple[al.Repeat, ...] = field(default=())
    turns: tuple[tuple[np.ndarray, float], ...] = field(default=())


def chance_ncc(goal: Pyramid, register: RegisterFn, surrogates: int = CHANCE_SURROGATES, seed: int = 0) -> float:
    """The best correlation the search and refinement reach between the goal's contact and
    unrelated contact images of the same power spectrum (phase-randomised surrogates of the
    goal's: the same blur, edge energy and orientation statistics, no structure); the maximum
    over ``surrogates``. Edge-dominated contacts (a key, straight ridges) reach far higher
    chance correlations than textured ones."""
    g = goal.full
    rng = np.random.default_rng(seed)
    f = np.fft.rfft2(g, axes=(0, 1))
    best = -1.0
    for _ in range(surrogates):
        phase = np.exp(1j * rng.uniform(0.0, 2 * np.pi, f.shape[:2]))[..., None]
        c = al.as_vectors(np.fft.irfft2(f * phase, s=g.shape[:2], axes=(0, 1)).astype(np.float32), g)
        h = register(Pyramid(c))
        if h is not None:
            best = max(best, h.ncc)
    return best


def turn_repeats(goal: Pyramid, context: RegistrationContext, floor: float) -> list[tuple[np.ndarray, float]]:
    """Where the goal's contact repeats itself turned: ``[(M, phi_deg), ...]`` with ``M`` a ``3x3``
    goal -> goal motion (``goal(M x) ~ goal(x)``) by ``phi`` within twice the rotation prior (only
    then can both poses lie inside it). The goal is searched against itself over every angle of the
    prior's grid and every shift; an angle is a repeat when the best correlation there is a local
    maximum that reaches ``floor`` after refinement and follows a correlation at least ``TURN_DROP``
    lower between it and no turn -- the contact decorrelates and matches itself again (a gear one
    tooth on). A contact symmetric under every turn (a washer) never decorrelates: that is the
    eigen-probes' case (theta free)."""
    sc, step, m = context.refine_scale, context.theta_step_deg, context.mid_scale
    n = max(2, int(round(2 * context.max_rotation_deg / step)))
    phis = np.arange(-n, n + 1) * step
    vol = al.search(goal[m], goal[m], context.center_px, m, phis, context.max_shift_px)
    flat = np.where(np.isfinite(vol.scores), vol.scores, -np.inf).reshape(len(phis), -1)
    curve, at = flat.max(1), flat.argmax(1)
    out: list[tuple[np.ndarray, float]] = []
    for i in range(1, len(phis) - 1):
        if abs(phis[i]) < 3 * step or not (curve[i] >= curve[i - 1] and curve[i] >= curve[i + 1]):
            continue
        lo, hi = sorted((i, n))
        if float(curve[lo:hi + 1].min()) > curve[i] - TURN_DROP:
            continue
        iv, iu = np.unravel_index(int(at[i]), vol.scores.shape[1:])
        w = vol.warp((i, int(iv), int(iu)))
        w1 = al.refine_scaled(goal[sc], goal[sc], w, sc)
        w = w1 if w1 is not None else w
        s_ = al.score(goal[sc], goal[sc], w, sc)
        if s_.ncc >= floor and s_.coverage >= context.min_coverage and abs(al.warp_angle_deg(w)) >= 2 * step:
            out.append((np.vstack([w, [0.0, 0.0, 1.0]]), float(al.warp_angle_deg(w))))
    return out


class RivalsVerifier(Verifier):
    """The default verdict (no options: every threshold is the pipeline's, in the context)."""

    def prepare(self, goal: Pyramid, context: RegistrationContext, register: RegisterFn) -> GoalEvidence:
        info = al.information(goal.full, context.center_px, scale=2)
        radius = contact_radius_px(goal.full, context.center_px)
        vals, eig = eigen_analysis(info, radius)
        chance = chance_ncc(goal, register) if context.chance_margin < 1.0 else -1.0
        floor = max(context.min_ncc, chance + context.chance_margin)
        reps: list[al.Repeat] = []
        if context.repeats:  # a lattice or parallel ridges: the goal decorrelates, then matches itself again
            m = context.mid_scale
            reps = al.repeats(goal[m], context.center_px, m, context.max_shift_px, context.min_separation_px,
                              floor=floor, valley_max=max(chance, 0.0))
        turns = turn_repeats(goal, context, floor) if context.repeats else []
        return GoalEvidence(info, radius, tuple(vals), tuple(eig), chance, floor, tuple(reps), tuple(turns))

    def judge(self, prepared: GoalEvidence, case: Registered, context: RegistrationContext,
              refiner: Refiner | None) -> ContactResult:
        return _Judgement(prepared, case, context, refiner).run()


class _Judgement:
    """One verdict: the case, the goal's evidence and the context, for the steps of :meth:`run`
    (made per call; nothing outlives it)."""

    def __init__(self, ev: GoalEvidence, case: Registered, ctx: RegistrationContext, refiner: Refiner | None) -> None:
        self.ev, self.case, self.ctx, self.refiner = ev, case, ctx, refiner
        self.goal, self.cur = case.goal, case.current
        self.turned: dict[int, tuple[float, tuple[float, float] | None]] = {}  # id(rival) -> (turn deg, centre px)

    def _hyp(self, warp: np.ndarray, scale: int, source: str) -> Hypothesis:
        return scored(self.goal, self.cur, warp, scale, source, self.ctx.calibration)

    def _distinct(self, a: Hypothesis, b: Hypothesis) -> bool:
        return distinct(a, b, self.ctx)

    def _refine(self, goal: np.ndarray, cur: np.ndarray, warp: np.ndarray, scale: int) -> np.ndarray | None:
        return self.refiner.refine(goal, cur, warp, scale) if self.refiner is not None else None

    def run(self) -> ContactResult:
        ctx, ev, case = self.ctx, self.ev, self.case
        best, hyps, before = case.best, case.candidates, case.previous
        res = ContactResult(best, refined=case.refined, candidates=hyps, eigenvalues=tuple(ev.eigenvalues))
        floor = res.ncc_floor = ev.floor
        if best.ncc < floor or best.coverage < ctx.min_coverage:
            chance = ""
            if floor > ctx.min_ncc or 0 <= ev.chance and best.ncc < ev.chance + ctx.chance_margin:
                chance = f"; this goal's contact reaches {ev.chance:.2f} by chance"
                if best.ncc < ev.chance + ctx.chance_margin:  # the search found only chance
                    chance += (", so the best match is no better than chance: its structure is too faint to tell "
                               "from the sensor's noise, or this is another object")
            res.reason = (f"the contact does not match the demonstration (correlation {best.ncc:.2f}, "
                          f"{100 * best.coverage:.0f}% of the goal's contact in view; needs >= {floor:.2f} and "
                          f">= {100 * ctx.min_coverage:.0f}%{chance})")
            if ctx.partial_views and best.ncc >= floor and best.coverage >= ctx.min_partial_coverage:
                close = self._global_ambiguity(res, hyps, before, probe_rivals=False)
                self._partial_view(res, close, f"only {100 * best.coverage:.0f}% of the goal's contact is in view "
                                               f"(correlation {best.ncc:.2f}; {100 * ctx.min_coverage:.0f}% are "
                                               f"needed to verify)")
            return res
        res.verified = True
        close = self._global_ambiguity(res, hyps, before)
        if res.theta_free:  # every step and the estimate itself claim no rotation
            without_rotation(res, ctx)
        if ctx.partial_views and best.coverage < PARTIAL_VIEW_COVERAGE:
            # most of the goal's contact is out of view: what would tell the explanations apart (or
            # show this one wrong) may be outside it, so the estimate is never trusted as full
            why = (f"{res.reason}, with only {100 * best.coverage:.0f}% of the goal's contact in view" if res.ambiguous
                   else f"only {100 * best.coverage:.0f}% of the goal's contact is in view (a verified estimate needs "
                        f"{100 * PARTIAL_VIEW_COVERAGE:.0f}%)")
            self._partial_view(res, close, why)
            return res
        # separate explanations only, and not a repeat of the goal (a new view cannot tell repeats apart:
        # the step is then along the constrained directions, rotation for a lattice)
        if ctx.cautious_steps and res.ambiguous and not res.repeat_rivals and all(r.source != "probe" for r in close):
            res.cautious_pose, n = self._least_motion(best, close)
            res.reason += f"; a damped step toward the least-motion of {n} explanations may tell them apart"
        if res.theta_free and not res.ambiguous:
            assert res.symmetry_center_px is not None
            c = f"({res.symmetry_center_px[0]:.0f}, {res.symmetry_center_px[1]:.0f}) px"
            res.reason = (f"the contact does not constrain the rotation: the demonstration's contact repeats itself "
                          f"turned by {res.symmetry_turn_deg:.1f} deg about {c} (a gear's teeth, a regular polygon); "
                          f"x and z are verified, theta only up to that turn" if res.symmetry_turn_deg else
                          f"the contact does not constrain the rotation: the demonstration's contact is symmetric under "
                          f"rotation about {c} (a washer, a round part); x and z are verified, theta is free")
        self._local_degeneracy(res)
        return res

    def _least_motion(self, best: Hypothesis, close: list[Hypothesis]) -> tuple[Pose2D, int]:
        """``PARTIAL_GAIN`` times the least-motion pose among the best and its ``close`` rivals that
        verify on their own overlap (the most cautious of the explanations), and how many there are.
        A probe's flatness (an edge leaving the view, straight ridges) says nothing about where
        along it the object is: probes are not explanations."""
        explanations = [best.pose] + [r.pose for r in close if r.source != "probe" and r.ncc >= self.ev.floor]
        p, k = min(explanations, key=lambda q: q.norm_mm), PARTIAL_GAIN
        return Pose2D(k * p.x_mm, k * p.z_mm, k * p.theta_deg), len(explanations)

    def _partial_view(self, res: ContactResult, close: list[Hypothesis], why: str) -> None:
        """Part of the goal's contact is out of view: ``res`` becomes a partial view whose step is
        ``PARTIAL_GAIN`` times the least-motion pose among the best and its ``close`` rivals (the most
        cautious explanation; it brings more of the contact into view). Never a convergence."""
        best = res.best
        assert best is not None
        res.ambiguous, res.unconstrained_dir, res.translation_free = False, None, False
        res.partial_view, res.free_kind = True, "partial"
        res.partial_pose, n = self._least_motion(best, close)
        res.reason = (f"{why}: a damped step toward the "
                      f"{'least-motion of ' + str(n) + ' explanations' if n > 1 else 'estimate'} "
                      f"brings more of it into view")

    def _told_apart_before(self, best: Hypothesis, rival: Hypothesis, sharp: float, before: PreviousView) -> bool:
        """Whether the previous grasp's view, moved by the commanded motion, rejects ``rival``:
        both poses carried back to that view (``command * pose``, refined there) and compared on
        the pixels both see; a rival that explained that view clearly worse than the best (beyond
        the same margin) is not a competitor. A periodic structure explains both views equally
        well at every period, so it stays ambiguous."""
        view, command, rs = before.view, before.command, self.ctx.refine_scale
        warps = []
        for h in (best, rival):
            w = al.pose_to_warp(command.compose(h.pose), self.ctx.calibration)
            w1 = self._refine(self.goal[rs], view[rs], w, rs)
            if w1 is not None and al.score(self.goal[rs], view[rs], w1, rs).ncc > al.score(self.goal[rs], view[rs], w, rs).ncc:
                w = w1
            warps.append(w)
        (pb, pr), share = al.compare_shared(self.goal[rs], view[rs], warps, rs)
        return share >= self.ctx.min_coverage and pb - pr >= self.ctx.ambiguity_margin * max(sharp, 1e-6)

    def _repeat_rivals(self, best: Hypothesis, hyps: list[Hypothesis], min_coverage: float) -> list[Hypothesis]:
        """The best pose moved by each of the goal's repeats (``current(W(x + T)) ~ goal(x)``) and
        turned by each of its turned repeats (``current(W M x) ~ goal(x)``, recorded in
        ``self.turned``): an existing hypothesis there, or one refined from there; kept when it
        verifies on its own (correlation >= the floor, coverage >= ``min_coverage``) within the priors."""
        ctx, rs, out = self.ctx, self.ctx.refine_scale, []
        starts: list[tuple[np.ndarray, tuple[float, tuple[float, float] | None] | None]] = []
        for r in self.ev.repeats:
            w = best.warp.copy()
            w[:, 2] = best.warp[:, :2] @ np.asarray(r.shift_px) + best.warp[:, 2]
            starts.append((w, None))
        for m, phi in self.ev.turns:
            starts.append(((np.vstack([best.warp, [0.0, 0.0, 1.0]]) @ m)[:2], (phi, fixed_point(m))))
        for w, turn in starts:
            at = Hypothesis(w, al.warp_to_pose(w, ctx.calibration), source="repeat")  # the pose only, unscored
            near = [k for k in hyps[1:] if not self._distinct(k, at) and self._distinct(k, best)]
            if near:
                h = max(near, key=lambda k: k.ncc)
            else:
                h = self._hyp(w, rs, "repeat")
                w1 = self._refine(self.goal[rs], self.cur[rs], w, rs)
                h1 = self._hyp(w1, rs, "repeat") if w1 is not None else h
                h = h1 if h1.ncc >= h.ncc else h
            ok = (h.ncc >= self.ev.floor and h.coverage >= min_coverage and self._distinct(h, best)
                  and abs(h.pose.theta_deg) <= ctx.max_rotation_deg
                  and math.hypot(h.pose.x_mm, h.pose.z_mm) <= ctx.max_shift_mm)
            if ok and all(h is not k for k in out):
                out.append(h)
                if turn is not None:
                    self.turned[id(h)] = turn
        return out

    def _turn_free(self, res: ContactResult, close: list[tuple[Hypothesis, float, float]]) -> list[tuple[Hypothesis, float, float]]:
        """A close turned repeat that moves the sensor's centre less than ``min_separation_mm``
        (the symmetry centre lies near it: a gear seen whole) differs from the best in theta only:
        ``res`` is theta free about the turn's centre and those rivals leave ``close``. A turn about
        a far centre moves the contact too: it stays, and the estimate is ambiguous."""
        assert res.best is not None
        best = res.best
        mine = [t for t in close if id(t[0]) in self.turned and self.turned[id(t[0])][1] is not None
                and float(np.linalg.norm(_translation(t[0].pose, best.pose))) < self.ctx.min_separation_mm]
        if not mine:
            return close
        phi, c = self.turned[id(mine[0][0])]
        assert c is not None
        res.theta_free, res.symmetry_center_px, res.free_kind = True, c, "rotation"
        res.symmetry_turn_deg = abs(phi)
        drop = {id(t[0]) for t in mine}
        return [t for t in close if id(t[0]) not in drop]

    def _global_ambiguity(self, res: ContactResult, hyps: list[Hypothesis], before: PreviousView | None = None,
                          probe_rivals: bool = True) -> list[Hypothesis]:
        """Rivals scored against the best on the pixels both see: the other optima (one period
        away), the best moved by ``min_separation_mm`` along 4 image directions and along the
        goal's least-constrained motions (any direction, and rotation). A rival within
        ``ambiguity_margin`` of the score's sharpness (its largest drop among the probes) makes
        ``res`` ambiguous, unless ``before`` (the previous view and the motion since) tells it
        apart; ``probe_rivals=False`` ignores the probes as rivals. The best moved by one of the
        goal's repeats is close whenever it verifies on its own. Returns the rivals that stay close."""
        best = res.best
        assert best is not None
        ctx = self.ctx
        rs, step = ctx.refine_scale, ctx.min_separation_px
        probes = []
        for du, dv in PROBES:
            w = best.warp + np.array([[0.0, 0.0, du * step], [0.0, 0.0, dv * step]])
            probes.append(Hypothesis(w, al.warp_to_pose(w, ctx.calibration), source="probe"))
        for e in self.ev.eigen:  # the least-constrained motions of the goal, any direction, and rotation
            for sign in (1.0, -1.0):  # goal(M x) ~ goal(x)  =>  current(W M x) ~ goal(x)
                w = (np.vstack([best.warp, [0.0, 0.0, 1.0]]) @ motion_warp(sign * e, step, ctx.center_px))[:2]
                probes.append(Hypothesis(w, al.warp_to_pose(w, ctx.calibration), source="probe", motion=sign * e))
        reps = (self._repeat_rivals(best, hyps, min(ctx.min_coverage, best.coverage))
                if self.ev.repeats or self.ev.turns else [])
        res.repeat_rivals = len(reps)
        rivals = [h for h in hyps[1:] if self._distinct(h, best) and all(h is not k for k in reps)] + reps + probes
        pairs = [(r, *sc) for r, sc in zip(rivals, al.compare_with(self.goal[rs], self.cur[rs], best.warp, [r.warp for r in rivals], rs))]
        sharp = max((sb - sr for r, sb, sr in pairs if r.source == "probe"), default=0.0)
        repeat = {id(k) for k in reps}
        close = [(r, sr, sb) for r, sb, sr in pairs
                 if id(r) in repeat or (sb - sr < ctx.ambiguity_margin * max(sharp, 1e-6)
                                        and (probe_rivals or r.source != "probe"))]
        if before is not None and close:  # the previous grasp may already tell them apart (not a repeat)
            kept = [t for t in close if id(t[0]) in repeat or not self._told_apart_before(best, t[0], sharp, before)]
            res.dismissed += len(close) - len(kept)
            close = kept
        close = self._turn_free(res, close)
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
        if id(runner) in self.turned:
            phi, c = self.turned[id(runner)]
            at = f"about ({c[0]:.0f}, {c[1]:.0f}) px " if c is not None else ""
            res.reason = (f"the contact fixes the pose only up to its rotational period: the demonstration's contact "
                          f"repeats itself turned by {abs(phi):.1f} deg {at}(a gear's teeth, a regular polygon) and the "
                          f"pose there, {n:.2f} mm and {runner.pose.theta_deg - best.pose.theta_deg:+.1f} deg away, also "
                          f"explains the image (correlation {s_r:.3f} vs {s_best:.3f}); if the rotation is known to be "
                          f"within {abs(phi) / 2:.1f} deg, set pipeline.max_rotation_deg below that")
            return [r for r, _, _ in close]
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
        rot = [t for t in close if t[0].motion is not None and rotation_share(t[0].motion, self.ev.radius_px) >= ROTATION_SHARE]
        if not rot:
            return close
        c = fixed_point(motion_warp(rot[0][0].motion, step, self.ctx.center_px))
        if c is None:
            return close
        assert res.best is not None
        res.theta_free, res.symmetry_center_px, res.free_kind = True, c, "rotation"
        at = res.best.warp @ np.array([c[0], c[1], 1.0])
        tol = 0.5 * self.ctx.min_separation_px
        turned = {id(t[0]) for t in rot}
        return [t for t in close if id(t[0]) not in turned and (t[0].source == "probe" or
                float(np.hypot(*(t[0].warp @ np.array([c[0], c[1], 1.0]) - at))) >= tol)]

    def _local_degeneracy(self, res: ContactResult) -> None:
        """The Cramér-Rao bound of the alignment (best pose's residual as noise): a direction
        constrained worse than ``precision_mm`` makes ``res`` ambiguous."""
        assert res.best is not None
        std = local_std(self.ev, res.best, self.ctx, conditional=res.theta_free)
        if std is None:
            return
        weak_std, strong_std, weak_dir = std
        res.std_mm = (weak_std, strong_std)
        if weak_std > self.ctx.precision_mm and not res.ambiguous:
            res.ambiguous, res.free_kind = True, "continuum"
            res.unconstrained_dir = weak_dir
            res.reason = (f"the contact does not constrain {direction_name(weak_dir)}: the image is nearly invariant "
                          f"along it (precision {weak_std:.2f} mm > {self.ctx.precision_mm:.2f} mm needed; straight "
                          f"ridges or a featureless relief)")


def without_rotation(res: ContactResult, context: RegistrationContext) -> None:
    """``res.best`` replaced by the equivalent pose without rotation (theta free: the symmetry
    centre's motion; the rotation is not claimed)."""
    assert res.best is not None and res.symmetry_center_px is not None
    b = res.best
    turn = np.vstack([al.rotation_warp(-al.warp_angle_deg(b.warp), res.symmetry_center_px), [0.0, 0.0, 1.0]])
    w = (np.vstack([b.warp, [0.0, 0.0, 1.0]]) @ turn)[:2]
    res.best = Hypothesis(w, al.warp_to_pose(w, context.calibration), b.ncc, b.coverage, b.residual, b.source)
    res.candidates = [res.best, *res.candidates[1:]]


def local_std(ev: GoalEvidence, best: Hypothesis, context: RegistrationContext,
              conditional: bool = False) -> tuple[float, float, tuple[float, float]] | None:
    """1-sigma translation precision (weakest, strongest, weakest direction in (x, z));
    ``conditional``: with the rotation held fixed (theta free: x, z of the symmetry centre)."""
    if not math.isfinite(best.residual):
        return None
    info = ev.info * max(best.coverage, 1e-3) / max(best.residual, 1e-6) ** 2
    try:
        cov = np.linalg.inv(info + np.eye(3) * 1e-12)
    except np.linalg.LinAlgError:
        return None
    if conditional:
        cov = np.linalg.inv(info[:2, :2] + np.eye(2) * 1e-12)
    t = cov[:2, :2] * context.mm_per_px ** 2  # marginal translation covariance, mm^2 (image axes)
    vals, vecs = np.linalg.eigh(t)
    axes = np.asarray(context.calibration.axes, float)
    d = axes @ vecs[:, 1]
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    return math.sqrt(max(vals[1], 0.0)), math.sqrt(max(vals[0], 0.0)), (float(d[0]), float(d[1]))
