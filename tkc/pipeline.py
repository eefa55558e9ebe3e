"""EstimateDisplacement: goal and current image -> correspondences -> dP. No hardware, no state
beyond the goal's descriptors (computed once per task)."""
from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

from tkc import registry
from tkc.demo import Demonstration
from tkc.errors import ConfigError, InputError
from tkc.geometry import SensorCalibration
from tkc.interfaces import Correspondence, DescriptorModel, DisplacementSolver
from tkc.types import DenseDescriptors, Estimate, Image, Pose2D


class Pipeline:
    """f^D, f^C and the solver, with the goal described once.

    Args:
        descriptor, correspondence, solver: plugins.
        min_score: pairs scoring below this, or marked invalid by the correspondence, are not used.
        max_residual_mm: a fit whose RMS residual exceeds this is not confident.
        partial_steps: with fewer usable pairs than the solver needs (but at least one), allow a
            translation-only step from the usable ones (brings features back into view); such an
            estimate never counts as convergence.
        extra_keypoints: besides the demonstration's K keypoints, match this many automatically
            proposed distinctive goal keypoints (tkc.keypoints) - with a robust solver this
            turns a single wrong match into an outlier instead of a wrong step.
        extra_min_separation_px: least distance between proposed keypoints (and from the demo's).
        extra_min_ratio: a proposed keypoint must be at least this fraction as distinctive as the
            least distinctive demonstrated keypoint (an object with no other distinctive place,
            like a plain block, then gets no extra keypoints).
        subtract_background: describe ``128 + background_gain * (image - background)`` instead of the
            raw image when the demonstration has a background frame (removes the sensor's vignetting
            and LED pattern, leaving the contact).
        background_gain: contrast of the difference image.
        coarse_registration: when the keypoints give no confident estimate (too few usable, e.g.
            they left the view, or no consistent fit), fall back to a translation-only step from
            aligning the background-subtracted contact images (tkc.registration; needs the
            demonstration's background frame). Never convergence.
        coarse_min_ncc: least correlation of the aligned contact images for that step; below it
            the estimate is refused.
        coarse_gain: fraction of the registered shift commanded (< 1 damps the step).
        coarse_max_shift_px: largest shift searched, px.
        coarse_min_shift_mm: a registered shift smaller than this cannot bring keypoints back into
            view (they leave it only at larger offsets): the estimate is refused instead.
    """

    def __init__(self, descriptor: DescriptorModel, correspondence: Correspondence, solver: DisplacementSolver,
                 min_score: float = 0.0, max_residual_mm: float = math.inf, partial_steps: bool = False,
                 extra_keypoints: int = 0, extra_min_separation_px: float = 24.0, extra_min_ratio: float = 0.8,
                 subtract_background: bool = False, background_gain: float = 2.0,
                 coarse_registration: bool = False, coarse_min_ncc: float = 0.5, coarse_gain: float = 1.0,
                 coarse_max_shift_px: float = 120.0, coarse_min_shift_mm: float = 1.0) -> None:
        self.descriptor, self.correspondence, self.solver = descriptor, correspondence, solver
        self.min_score, self.max_residual_mm = float(min_score), float(max_residual_mm)
        self.partial_steps = bool(partial_steps)
        self.extra_keypoints, self.extra_sep = int(extra_keypoints), float(extra_min_separation_px)
        self.extra_min_ratio = float(extra_min_ratio)
        self.keypoints_uv: np.ndarray | None = None
        self.subtract_background, self.background_gain = bool(subtract_background), float(background_gain)
        self.coarse_registration, self.coarse_min_ncc = bool(coarse_registration), float(coarse_min_ncc)
        self.coarse_gain, self.coarse_max_shift_px = float(coarse_gain), float(coarse_max_shift_px)
        self.coarse_min_shift_mm = float(coarse_min_shift_mm)
        self.demo: Demonstration | None = None
        self.goal: DenseDescriptors | None = None
        self._goal_contact: np.ndarray | None = None  # the goal's contact-strength map (coarse registration)

    def preprocess(self, image: Image) -> Image:
        """The image the descriptor sees: background-subtracted if configured and available."""
        bg = self.demo.background if self.demo is not None else None
        if not self.subtract_background or bg is None:
            return image
        diff = 128.0 + self.background_gain * (image.astype(np.float32) - bg.astype(np.float32))
        return np.clip(diff, 0, 255).astype(np.uint8)

    @property
    def calibration(self) -> SensorCalibration:
        assert self.demo is not None
        return self.demo.calibration

    def set_goal(self, demo: Demonstration) -> None:
        """Describe the goal image once; checks K against the solver."""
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
        self.demo = demo
        self._goal_contact = None
        self.goal = self.descriptor.describe_one(self.preprocess(demo.image))
        self.keypoints_uv = demo.keypoints_uv
        n_extra = self.extra_keypoints if most is None else min(self.extra_keypoints, most - k)
        if n_extra > 0:  # a solver with a fixed K (two_point) gets no extras
            self.keypoints_uv = np.concatenate([demo.keypoints_uv, self._propose(demo.keypoints_uv)[:n_extra]])

    def _propose(self, fixed: np.ndarray) -> np.ndarray:
        """Up to ``extra_keypoints`` goal keypoints at least as distinctive as ``extra_min_ratio``
        times the least distinctive demonstrated keypoint, spread apart and away from the border."""
        from tkc.keypoints import distinctiveness

        assert self.goal is not None
        uv, score = distinctiveness(self.goal)
        h, w = self.goal.image_size
        border = 0.08 * min(h, w)
        near = np.array([np.hypot(*(uv - k).T).argmin() for k in fixed])
        floor = self.extra_min_ratio * float(np.min(score[near]))
        inside = (uv[:, 0] >= border) & (uv[:, 0] <= w - 1 - border) & (uv[:, 1] >= border) & (uv[:, 1] <= h - 1 - border)
        score = np.where(inside & (score >= floor), score, -np.inf)
        for k in fixed:
            score = np.where(np.hypot(*(uv - k).T) < self.extra_sep, -np.inf, score)
        chosen = []
        while len(chosen) < self.extra_keypoints:
            i = int(np.argmax(score))
            if not np.isfinite(score[i]):
                break
            chosen.append(uv[i])
            score = np.where(np.hypot(*(uv - uv[i]).T) < self.extra_sep, -np.inf, score)
        return np.asarray(chosen, dtype=np.float64).reshape(-1, 2)

    def estimate(self, image: Image, goal_uv: np.ndarray | None = None) -> Estimate:
        """Estimate dP from one current image (uint8 ``[H, W, 3]`` RGB of the demonstration's size)."""
        if self.demo is None or self.goal is None:
            raise RuntimeError("Pipeline.set_goal(demo) must be called before estimate()")
        image = np.asarray(image)
        if image.shape != self.demo.image.shape:
            raise InputError(
                f"current image is {_shape(image)} but the demonstration's goal image is {_shape(self.demo.image)}; "
                f"capture with the same sensor settings as the demonstration"
            )
        goal_uv = self.keypoints_uv if goal_uv is None else np.asarray(goal_uv, dtype=np.float64)
        t0 = time.perf_counter()
        cur = self.descriptor.describe_one(self.preprocess(image))
        t1 = time.perf_counter()
        matches = self.correspondence.match(self.goal, cur, goal_uv)
        t2 = time.perf_counter()
        calib = self.calibration
        g_mm, c_mm = calib.px_to_mm(matches.goal_uv), calib.px_to_mm(matches.current_uv)
        used = matches.valid_mask & (np.asarray(matches.scores) >= self.min_score)
        need = getattr(self.solver, "min_points", 2)
        reasons: list[str] = []
        partial = coarse = False
        if used.sum() >= need:
            transform, rms = self.solver.solve(g_mm[used], c_mm[used], matches.scores[used])
            if rms > self.max_residual_mm:
                reasons.append(f"fit residual {rms:.3f} mm > max_residual_mm {self.max_residual_mm}")
        elif used.sum() >= 1 and self.partial_steps:
            shift = (c_mm[used] - g_mm[used]).mean(axis=0)
            transform, rms, partial = Pose2D(float(shift[0]), float(shift[1]), 0.0), 0.0, True
        else:
            transform, rms = Pose2D(), math.inf
            reasons.append(f"only {int(used.sum())} of {len(used)} keypoints matched with score >= "
                           f"{self.min_score} and passed the correspondence's checks; {need} needed")
        if reasons and self.coarse_registration and self.demo.background is not None:
            # the keypoints cannot be trusted (out of view, or no consistent fit): ask the contact
            shift, why = self._coarse(image)
            if shift is not None:
                transform, rms, partial, coarse, reasons = shift, 0.0, True, True, []
            else:
                reasons.append(why)
        t3 = time.perf_counter()
        return Estimate(
            matches=matches, transform=transform, displacement=transform.inverse(), command=transform,
            residual_mm=rms, confident=not reasons, reason="; ".join(reasons),
            timings_s={"describe": t1 - t0, "match": t2 - t1, "solve": t3 - t2}, used=used, partial=partial,
            coarse=coarse,
        )

    def _coarse(self, image: Image) -> tuple[Pose2D | None, str]:
        """Translation-only object motion from the contact images, or None and why not."""
        from tkc.registration import contact_strength, register_images

        assert self.demo is not None and self.demo.background is not None
        if self._goal_contact is None:  # once per task
            self._goal_contact = contact_strength(self.demo.image, self.demo.background)
        r = register_images(self.demo.image, image, self.demo.background, self.coarse_max_shift_px,
                            goal_map=self._goal_contact)
        if r is None:
            return None, "coarse registration found no usable overlap"
        if r.ncc < self.coarse_min_ncc:
            return None, f"coarse registration of the contact images is unsure (correlation {r.ncc:.2f} < {self.coarse_min_ncc})"
        centre = np.asarray(self.calibration.center_px, dtype=np.float64)
        moved = self.calibration.px_to_mm(centre + np.asarray(r.shift_px)) - self.calibration.px_to_mm(centre)
        x, z = (self.coarse_gain * moved[0]).tolist()
        if math.hypot(x, z) < self.coarse_min_shift_mm:
            return None, (f"coarse registration finds the contact where the goal has it (shift {math.hypot(x, z):.2f} mm "
                          f"< coarse_min_shift_mm {self.coarse_min_shift_mm}); a step would not help")
        return Pose2D(float(x), float(z), 0.0), ""


def _shape(img: np.ndarray) -> str:
    return "x".join(map(str, img.shape))


def build_pipeline(cfg: Mapping[str, Any], context: registry.BuildContext | None = None) -> Pipeline:
    """Build from a composed config with ``descriptor``, ``correspondence``, ``solver``, ``confidence``,
    ``pipeline`` (overridden key by key by ``task.pipeline``)."""
    conf = dict(cfg.get("confidence") or {})
    task = cfg.get("task") or {}
    pipe = {**dict(cfg.get("pipeline") or {}), **dict(task.get("pipeline") or {})}  # the task's hints win
    bad = set(conf) - {"min_score", "max_residual_mm", "partial_steps"} | (
        set(pipe) - {"extra_keypoints", "extra_min_separation_px", "extra_min_ratio", "subtract_background",
                        "background_gain", "coarse_registration", "coarse_min_ncc", "coarse_gain", "coarse_max_shift_px",
                        "coarse_min_shift_mm"})
    if bad:
        raise ConfigError(f"unknown confidence/pipeline option(s) {sorted(bad)}; see conf/config.yaml")
    return Pipeline(
        registry.build("descriptor", cfg["descriptor"], context),
        registry.build("correspondence", cfg["correspondence"], context),
        registry.build("solver", cfg["solver"], context),
        min_score=float(conf.get("min_score", 0.0)),
        max_residual_mm=float(conf.get("max_residual_mm", math.inf)),
        partial_steps=bool(conf.get("partial_steps", False)),
        extra_keypoints=int(pipe.get("extra_keypoints", 0)),
        extra_min_separation_px=float(pipe.get("extra_min_separation_px", 24.0)),
        extra_min_ratio=float(pipe.get("extra_min_ratio", 0.8)),
        subtract_background=bool(pipe.get("subtract_background", False)),
        background_gain=float(pipe.get("background_gain", 2.0)),
        coarse_registration=bool(pipe.get("coarse_registration", False)),
        coarse_min_ncc=float(pipe.get("coarse_min_ncc", 0.5)),
        coarse_gain=float(pipe.get("coarse_gain", 1.0)),
        coarse_max_shift_px=float(pipe.get("coarse_max_shift_px", 120.0)),
        coarse_min_shift_mm=float(pipe.get("coarse_min_shift_mm", 1.0)),
    )
