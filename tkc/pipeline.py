"""EstimateDisplacement as a staged two-view pipeline: goal and current image -> dP, with a kind
that says how far the estimate can be trusted. No hardware, no state beyond the goal's.

Stages (each a small object or function with typed input and output)::

    preprocess   image -> the image descriptors see (background-subtracted)        Pipeline.preprocess
    describe     image -> DenseDescriptors                         (tkc.descriptor plugin)
    match        goal + current descriptors, goal keypoints -> Matches (tkc.correspondence plugin)
    solve        keypoint pairs (mm) -> SolverResult(pose, rms, inliers) (tkc.solver plugin)
    field        image -> dense field [H, W, C] of the descriptor                 tkc.field
    search       fields -> separated global optima over (x, z, theta)       (tkc.search plugin)
    refine       each candidate -> sub-pixel direct alignment               (tkc.refiner plugin)
    verify       best pose: does it explain the image; is another pose as good? (tkc.verifier plugin)

(tkc.contact runs the last three in order; tkc.registration holds what they exchange.)

Estimate kinds: ``full`` (verified, unambiguous: may converge), ``partial`` (a step that only
brings features back into view, or only along the constrained directions; never convergence),
``ambiguous`` (the contact does not determine the pose; the reason names the direction),
``refused`` (nothing trustworthy).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import torch

from tkc import registry
from tkc.alignment import contact_strength
from tkc.contact import ContactEstimator, ContactResult
from tkc.contracts import check_descriptors, solver_result
from tkc.demo import Demonstration, check_separation
from tkc.errors import ConfigError, InputError
from tkc.field import field_of
from tkc.geometry import SensorCalibration
from tkc.interfaces import Correspondence, DescriptorModel, DisplacementSolver, GlobalSearch, Refiner, Verifier
from tkc.keypoints import propose_on_contact
from tkc.registration import RegistrationContext
from tkc.settings import ConfidenceSettings, PipelineSettings, Settings, settings_of  # the nodes: re-exported
from tkc.types import DenseDescriptors, Estimate, Image, Matches, Pose2D, SolverResult




#: a no-contact frame's 99.5th-percentile difference to the background is ~2.7x its median (noise,
#: drift); frames with contact measured 3.9 (the relief) to 14 (the block), except full-field ridges
#: (the thread, 3.0): such a frame passes, and a contact taken against it fails verification
UNTOUCHED_PEAK = 3.5


def _shape(img: np.ndarray) -> str:
    return "x".join(map(str, img.shape))


def _name(plugin: Any) -> str:
    return str(getattr(plugin, "name", type(plugin).__name__))


class NonFinite(Exception):
    """A stage returned NaN or infinity; the message is the refusal's reason (one sentence)."""


def finite_pose(p: Pose2D) -> bool:
    """Whether all three components of ``p`` are finite numbers."""
    return all(math.isfinite(float(v)) for v in (p.x_mm, p.z_mm, p.theta_deg))


def show_pose(p: Pose2D) -> str:
    """``(nan mm, +0.000 mm, +0.00 deg)``: a pose as a reason shows it."""
    return f"({p.x_mm:+.3f} mm, {p.z_mm:+.3f} mm, {p.theta_deg:+.2f} deg)".replace("+nan", "nan").replace("+inf", "inf")


def _check_descriptors(d: DenseDescriptors, who: str, what: str, then: str) -> None:
    """Raise NonFinite if the descriptors ``d`` of ``what`` hold NaN or infinity (``then``: the
    sentence's end)."""
    t = d.desc
    if t.is_floating_point() and t.dtype != torch.float64 and bool(torch.isfinite(t.sum(dtype=torch.float64))):
        return  # NaN or inf in any cell makes the sum non-finite; a finite float32 map cannot overflow it (~10x faster)
    if not bool(torch.isfinite(t).all()):
        raise NonFinite(f"descriptor {who!r} returned non-finite descriptors (NaN or inf) for {what}{then}")


def _check_matches(m: Matches, who: str) -> None:
    """Raise NonFinite if a valid match has a non-finite location or score."""
    valid = m.valid_mask
    uv, sc = np.asarray(m.current_uv, dtype=np.float64), np.asarray(m.scores, dtype=np.float64)
    bad = valid & ~(np.isfinite(uv).all(axis=1) & np.isfinite(sc))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise NonFinite(f"correspondence {who!r} returned a non-finite match for {int(bad.sum())} of {len(bad)} "
                        f"keypoints (keypoint {i}: ({uv[i, 0]}, {uv[i, 1]}) px, score {sc[i]}); the step is refused "
                        f"(a bug in the correspondence plugin)")


def _drawable(m: Matches) -> Matches:
    """``m`` with its non-finite matches marked invalid and put on their goal keypoint (records and
    figures of a refused estimate stay finite)."""
    uv, sc = np.asarray(m.current_uv, dtype=np.float64), np.asarray(m.scores, dtype=np.float64)
    ok = np.isfinite(uv).all(axis=1) & np.isfinite(sc)
    if ok.all():
        return m
    goal = np.asarray(m.goal_uv, dtype=np.float64)
    return Matches(goal, np.where(ok[:, None], uv, goal), np.where(ok, sc, 0.0), None, m.valid_mask & ok)


class Pipeline:
    """The stages, with the goal prepared once.

    Args:
        descriptor, correspondence, solver: plugins.
        settings: the ``pipeline`` node; confidence: the ``confidence`` node (defaults if None).
        stages: the ``search``, ``refiner`` and ``verifier`` plugins (default
            :func:`tkc.contact.default_stages`).
    """

    def __init__(self, descriptor: DescriptorModel, correspondence: Correspondence, solver: DisplacementSolver,
                 settings: PipelineSettings | None = None, confidence: ConfidenceSettings | None = None,
                 stages: tuple[GlobalSearch, Refiner, Verifier] | None = None) -> None:
        self.descriptor, self.correspondence, self.solver = descriptor, correspondence, solver
        self.stages = stages
        self.settings = settings or PipelineSettings()
        self.confidence = confidence or ConfidenceSettings()
        self.demo: Demonstration | None = None
        self.goal: DenseDescriptors | None = None
        self.keypoints_uv: np.ndarray | None = None
        self.contact: ContactEstimator | None = None
        self._goal_strength: float | None = None
        self._described: tuple[Image, Image | None, DenseDescriptors] | None = None
        self.field_info: dict[str, Any] = {}

    # ---- preprocess -------------------------------------------------------------------------
    def preprocess(self, image: Image, background: Image | None = None) -> Image:
        """The image the descriptor sees: background-subtracted if configured and available
        (``background``: this grasp's no-contact frame, default the demonstration's)."""
        bg = background if background is not None else self.demo.background if self.demo is not None else None
        if not self.settings.subtract_background or bg is None:
            return image
        diff = 128.0 + self.settings.background_gain * (image.astype(np.float32) - bg.astype(np.float32))
        return np.clip(diff, 0, 255).astype(np.uint8)

    @property
    def calibration(self) -> SensorCalibration:
        assert self.demo is not None
        return self.demo.calibration

    def set_goal(self, demo: Demonstration) -> None:
        """Describe the goal once, choose the keypoints, prepare the contact stages; checks K."""
        k = len(demo.keypoints_uv)
        need = getattr(self.solver, "min_points", 2)
        if k < need:
            raise ConfigError(
                f"solver {self.solver.name!r} needs at least {need} keypoints but the demonstration has {k}; "
                f"add keypoints (task.keypoints_uv) or pick another solver"
            )
        most = getattr(self.solver, "max_points", None)
        if most is not None and k > most:
            exactly = "exactly" if most == need else "at most"
            raise ConfigError(f"solver {self.solver.name} needs {exactly} {most} keypoints, the demonstration has {k}; "
                              f"use solver=rigid or solver=ransac")
        if need >= 2:  # a solver that measures rotation needs its keypoints apart
            check_separation(demo.keypoints_uv, "the demonstration's keypoints",
                             f"solver {_name(self.solver)!r} needs them apart; give distinct keypoints "
                             f"(task.keypoints_uv, task.demo_keypoints_uv or tkc demo --keypoints)")
        self.demo = demo
        self._described = None
        self.goal = self.describe_image(demo.image)
        try:
            _check_descriptors(self.goal, _name(self.descriptor), "the goal image",
                               " (a bug in the descriptor plugin); pick another descriptor")
        except NonFinite as e:
            raise ConfigError(str(e)) from None
        self._goal_strength = None  # what a contact looks like here (Pipeline.untouched)
        if demo.background is not None:
            self._goal_strength = float(np.percentile(contact_strength(demo.image, demo.background, floor=False), 99.5))
        self.keypoints_uv = demo.keypoints_uv
        s = self.settings
        n_extra = s.extra_keypoints if most is None else min(s.extra_keypoints, most - k)
        if n_extra > 0:  # a solver with a fixed K (two_point) gets no extras
            self.keypoints_uv = np.concatenate([demo.keypoints_uv, self._propose(demo.keypoints_uv, n_extra)])
        self.contact = None
        self.field_info = {}
        if s.contact:
            field, self.field_info = field_of(self.descriptor, self.describe_image, demo.image, demo.background)
            search, refiner, verifier = self.stages or (None, None, None)
            self.contact = ContactEstimator(demo.calibration, RegistrationContext.of(demo.calibration, s),
                                            search=search, refiner=refiner, verifier=verifier, field=field)
            self.contact.set_goal(demo.image, demo.background)
            self.field_info["channels"] = self.contact.channels

    def _propose(self, fixed: np.ndarray, n: int) -> np.ndarray:
        """Up to ``n`` extra goal keypoints on the contact (:func:`tkc.keypoints.propose_on_contact`)."""
        assert self.goal is not None and self.demo is not None
        return propose_on_contact(self.goal, fixed, n, self.settings.extra_min_ratio, self.settings.extra_min_separation_px,
                                  self.demo.image, self.demo.background)

    # ---- describe + match + solve -----------------------------------------------------------
    def match(self, image: Image, goal_uv: np.ndarray | None = None, background: Image | None = None) -> Matches:
        """Describe ``image`` and match the goal keypoints in it; raises :class:`NonFinite` when the
        descriptor returns NaN or inf."""
        assert self.goal is not None
        cur = self.describe_image(image, background)
        _check_descriptors(cur, _name(self.descriptor), "the current image",
                           "; the step is refused (a bug in the descriptor plugin)")
        return self.match_described(cur, goal_uv)

    def describe_batch(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        """The descriptor's output for each of ``images`` (preprocessed as :meth:`estimate` does),
        described in one batch; a contract violation names the plugin. Not cached."""
        pre = [self.preprocess(im) for im in images]
        descs = self.descriptor.describe(pre)
        for d in descs:
            check_descriptors(self.descriptor, d, pre[0].shape)
        return list(descs)

    def match_described(self, current: DenseDescriptors, goal_uv: np.ndarray | None = None) -> Matches:
        """The goal keypoints (default :attr:`keypoints_uv`, ``[K, 2]`` px) matched in the current
        image's descriptors ``current`` by the correspondence plugin."""
        assert self.goal is not None
        goal_uv = self.keypoints_uv if goal_uv is None else np.asarray(goal_uv, dtype=np.float64)
        return self.correspondence.match(self.goal, current, goal_uv)

    def describe_image(self, image: Image, background: Image | None = None) -> DenseDescriptors:
        """The descriptor's output for ``image`` (preprocessed against ``background``); the last
        one is kept, so the keypoint stage and a descriptor field describe an image once."""
        if background is None and self.demo is not None:
            background = self.demo.background  # what preprocess uses then
        last = self._described
        if last is not None and last[0] is image and last[1] is background:
            return last[2]
        d = self.descriptor.describe_one(self.preprocess(image, background))
        check_descriptors(self.descriptor, d, image.shape)  # a contract violation names the plugin
        self._described = (image, background, d)  # holds the arrays: their ids stay theirs
        return d

    def solve(self, matches: Matches) -> tuple[SolverResult | None, np.ndarray, str]:
        """The keypoint fit: ``(result or None, used mask [K], reason if None)``; raises
        :class:`NonFinite` when the solver returns NaN or inf."""
        calib = self.calibration
        with np.errstate(invalid="ignore", over="ignore"):  # NaN on matches marked invalid: left out below
            g_mm, c_mm = calib.px_to_mm(matches.goal_uv), calib.px_to_mm(matches.current_uv)
        used = matches.valid_mask & (np.asarray(matches.scores) >= self.confidence.min_score)
        need = getattr(self.solver, "min_points", 2)
        if used.sum() < need:
            return None, used, (f"only {int(used.sum())} of {len(used)} keypoints matched with score >= "
                                f"{self.confidence.min_score} and passed the correspondence's checks; {need} needed")
        res = solver_result(self.solver, self.solver.solve(g_mm[used], c_mm[used], matches.scores[used]))
        inl = np.zeros(len(used), bool)
        if res.inliers is not None and len(res.inliers) == int(used.sum()):
            inl[np.flatnonzero(used)] = np.asarray(res.inliers, bool)
        else:
            inl = used.copy()
        res = SolverResult(res.pose, res.rms, inl)
        if not finite_pose(res.pose) or math.isnan(res.rms):
            raise NonFinite(f"solver {_name(self.solver)!r} returned a non-finite pose {show_pose(res.pose)} "
                            f"with rms {res.rms} mm; the step is refused (a bug in the solver plugin)")
        if not math.isfinite(res.rms) or res.rms > self.confidence.max_residual_mm:
            return None, used, f"keypoint fit residual {res.rms:.3f} mm > max_residual_mm {self.confidence.max_residual_mm}"
        return res, used, ""

    # ---- the whole estimate -----------------------------------------------------------------
    def estimate(self, image: Image, goal_uv: np.ndarray | None = None, matches: Matches | None = None,
                 background: Image | None = None) -> Estimate:
        """Estimate dP from one current image (uint8 ``[H, W, 3]`` RGB of the demonstration's size).

        ``matches``: precomputed correspondences (offline eval replays cached ones); the image is
        then used by the contact stages only. ``background``: a no-contact frame of this grasp
        (see :meth:`untouched`), default the demonstration's.
        """
        if self.demo is None or self.goal is None:
            raise RuntimeError("Pipeline.set_goal(demo) must be called before estimate()")
        image = np.asarray(image)
        if image.shape != self.demo.image.shape:
            raise InputError(
                f"current image is {_shape(image)} but the demonstration's goal image is {_shape(self.demo.image)}; "
                f"capture with the same sensor settings as the demonstration"
            )
        if background is not None and np.asarray(background).shape != image.shape:
            raise InputError(f"the no-contact frame is {_shape(np.asarray(background))} but the image is {_shape(image)}")
        est = self._estimate(image, goal_uv, matches, background)
        if not finite_pose(est.transform):  # the last line of defence: no stage may hand on NaN or inf
            stage = "the contact stage" if self.contact is not None else "the keypoint step"
            return self._refused_non_finite(f"{stage} returned a non-finite pose {show_pose(est.transform)}; "
                                            f"the step is refused (a bug in tkc or a plugin)", est.matches)
        return est

    def _refused_non_finite(self, reason: str, matches: Matches | None) -> Estimate:
        """A refused estimate (no motion) for a stage that returned NaN or inf; its matches finite."""
        if matches is None:  # the descriptor failed: nothing was matched
            k = len(self.keypoints_uv) if self.keypoints_uv is not None else 0
            uv = np.asarray(self.keypoints_uv, dtype=np.float64).reshape(k, 2)
            matches = Matches(uv, uv.copy(), np.zeros(k), None, np.zeros(k, bool))
        m = _drawable(matches)
        none = np.zeros(len(m.scores), bool)
        return Estimate.of(Pose2D(), "refused", matches=m, reason=reason, residual_mm=math.inf, used=none, inliers=none)

    def _estimate(self, image: Image, goal_uv: np.ndarray | None, matches: Matches | None,
                  background: Image | None) -> Estimate:
        """The stages of :meth:`estimate` on a checked image."""
        t0 = time.perf_counter()
        try:
            if matches is None:
                matches = self.match(image, goal_uv, background)
            _check_matches(matches, _name(self.correspondence))
            t1 = time.perf_counter()
            fit, used, why = self.solve(matches)
        except NonFinite as e:
            return self._refused_non_finite(str(e), matches)
        t2 = time.perf_counter()
        inliers = fit.inliers if fit is not None else np.zeros(len(used), bool)
        timings = {"describe_match": t1 - t0, "solve": t2 - t1}
        common = dict(matches=matches, used=used, inliers=inliers, timings_s=timings)
        if self.contact is None:
            return self._keypoints_only(fit, used, why, matches, common)
        res = self.contact.estimate(image, [fit.pose] if fit is not None else [], background=background)
        timings["contact"] = time.perf_counter() - t2
        rms = fit.rms if fit is not None else math.inf
        if res.partial_view and res.partial_pose is not None:  # part of the contact out of view: a damped step
            return Estimate.of(res.partial_pose, "partial", reason=res.reason, residual_mm=rms, contact=res, **common)
        if res.best is None or not res.verified:
            reason = res.reason + (f"; {why}" if why else "")
            pose = res.best.pose if res.best is not None else Pose2D()
            return Estimate.of(pose, "refused", reason=reason, residual_mm=rms, contact=res, **common)
        if res.ambiguous:
            step = res.cautious_pose if res.cautious_pose is not None else _constrained(res)
            return Estimate.of(step, "ambiguous", reason=res.reason, residual_mm=rms, contact=res, **common)
        return Estimate.of(res.best.pose, "full", residual_mm=rms, contact=res, reason=res.reason if res.theta_free else "",
                           theta_free=res.theta_free, **common)

    def untouched(self, frame: Image) -> bool:
        """Whether ``frame`` (taken with the gripper open) shows no contact. Its band-passed
        difference to the demonstration's background (:func:`tkc.alignment.contact_strength`
        before the noise floor is taken off) has no outliers (the 99.5th percentile within
        ``UNTOUCHED_PEAK`` times the median: noise and the sensor's drift only), or stays below a
        quarter of the goal's own contact. False without a demonstration background, or for a
        frame of another size."""
        demo = self.demo
        frame = np.asarray(frame)
        if demo is None or demo.background is None or frame.shape != demo.background.shape:
            return False
        assert self._goal_strength is not None  # set with the goal
        s = contact_strength(frame, demo.background, floor=False)
        peak, typical = float(np.percentile(s, 99.5)), float(np.median(s))
        return peak <= UNTOUCHED_PEAK * typical or peak <= 0.25 * self._goal_strength

    def moved(self, command: Pose2D) -> None:
        """The loop moved the gripper by ``command`` since the last estimate (see
        :meth:`tkc.contact.ContactEstimator.moved`: that view becomes evidence for the next one)."""
        if self.contact is not None:
            self.contact.moved(command)

    def _keypoints_only(self, fit: SolverResult | None, used: np.ndarray, why: str, matches: Matches,
                        common: dict[str, Any]) -> Estimate:
        """The paper's path: the keypoint fit alone (no contact verification)."""
        if fit is not None:
            return Estimate.of(fit.pose, "full", residual_mm=fit.rms, **common)
        calib = self.calibration
        if used.sum() >= 1 and self.confidence.partial_steps:
            shift = (calib.px_to_mm(matches.current_uv[used]) - calib.px_to_mm(matches.goal_uv[used])).mean(axis=0)
            return Estimate.of(Pose2D(float(shift[0]), float(shift[1]), 0.0), "partial", residual_mm=0.0,
                               reason="too few keypoint pairs: a translation-only step", **common)
        return Estimate.of(Pose2D(), "refused", reason=why, residual_mm=math.inf, **common)


def _constrained(res: ContactResult) -> Pose2D:
    """The best pose's motion along the constrained directions only (its component along the
    unconstrained direction removed; no rotation when rotation itself is the ambiguity)."""
    assert res.best is not None
    p = res.best.pose
    d = res.unconstrained_dir
    if res.translation_free:
        return Pose2D(0.0, 0.0, p.theta_deg)
    if d is None:
        return Pose2D(p.x_mm, p.z_mm, 0.0)
    along = p.x_mm * d[0] + p.z_mm * d[1]
    return Pose2D(p.x_mm - along * d[0], p.z_mm - along * d[1], p.theta_deg)


def build_pipeline(cfg: Settings | Mapping[str, Any], context: registry.BuildContext | None = None) -> Pipeline:
    """The pipeline of checked settings: the selected ``descriptor``, ``correspondence`` and
    ``solver``, and the ``pipeline`` / ``confidence`` nodes with the task's hints applied
    (:attr:`Settings.pipeline <tkc.settings.Settings.pipeline>`). A plain config is checked on
    entry (:func:`tkc.settings.settings_of`)."""
    s = settings_of(cfg)
    return Pipeline(
        registry.build("descriptor", s.plugin("descriptor"), context),
        registry.build("correspondence", s.plugin("correspondence"), context),
        registry.build("solver", s.plugin("solver"), context),
        s.pipeline, s.confidence,
        tuple(registry.build(k, s.plugin(k).as_config(), context) for k in ("search", "refiner", "verifier")),
    )
