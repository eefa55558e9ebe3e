"""Displacement solvers: keypoint pairs in the gripper plane (mm) -> rigid motion."""
from __future__ import annotations

from typing import Annotated

import numpy as np

from tkc.errors import ConfigError
from tkc.geometry import fit_rigid, fit_two_point
from tkc.interfaces import DisplacementSolver
from tkc.settings import Range, checked
from tkc.types import Pose2D, SolverResult


class TwoPointSolver(DisplacementSolver):
    """The paper's estimate: the angle between the two keypoints' segments and the shift of
    their midpoint. Needs exactly K = 2 (extra keypoints are an error, not silently dropped)."""

    min_points = 2
    max_points = 2

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> SolverResult:
        if len(goal_mm) != 2:
            raise ConfigError(
                f"solver two_point needs exactly 2 keypoints, the demonstration has {len(goal_mm)}; "
                f"use solver=rigid for K >= 2"
            )
        return SolverResult(*fit_two_point(goal_mm, current_mm))


class RigidSolver(DisplacementSolver):
    """Least-squares 2-D rigid fit for K >= 2 (no scale, never a reflection).

    Args:
        weighted: weight each pair by its correspondence score.
    """

    min_points = 2

    @checked("solver")
    def __init__(self, weighted: bool = False) -> None:
        self.weighted = bool(weighted)

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> SolverResult:
        if len(goal_mm) < 2:
            raise ConfigError(f"solver rigid needs at least 2 keypoints, got {len(goal_mm)}")
        return SolverResult(*fit_rigid(goal_mm, current_mm, np.asarray(scores) if self.weighted else None))


class RansacSolver(DisplacementSolver):
    """Robust rigid fit: 2-point hypotheses, inliers within ``inlier_mm``, weighted refit.

    With many keypoints (e.g. ``pipeline`` extra keypoints), wrong matches - a corner matched to
    the opposite corner, a tooth matched one pitch off - become outliers instead of bending the
    estimate. The RMS residual returned is over the inliers; with fewer than ``min_inliers``
    inliers it is ``inf`` (the pipeline then refuses the step).

    Args:
        inlier_mm: inlier distance after the fit, mm.
        min_inliers: fewest inliers for a valid fit.
        weighted: weight the refit by correspondence score.
        max_rotation_deg: the largest object rotation a hypothesis may have (a prior on how far a
            grasp turns the object); hypotheses beyond it are discarded, so a periodic structure
            (gear teeth matched one pitch off about the gear's centre) cannot win with a large
            wrong rotation. null = no prior.
    """

    min_points = 2

    @checked("solver")
    def __init__(self, inlier_mm: Annotated[float, Range(gt=0)] = 0.4, min_inliers: Annotated[int, Range(ge=2)] = 2,
                 weighted: bool = True, max_rotation_deg: Annotated[float, Range(gt=0)] | None = 10.0) -> None:
        self.inlier_mm, self.min_inliers, self.weighted = float(inlier_mm), int(min_inliers), bool(weighted)
        self.max_rotation_deg = None if max_rotation_deg is None else float(max_rotation_deg)

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> SolverResult:
        g, c = np.asarray(goal_mm, float), np.asarray(current_mm, float)
        k = len(g)
        if k < 2:
            raise ConfigError(f"solver ransac needs at least 2 keypoints, got {k}")
        w = np.asarray(scores, float) if self.weighted else np.ones(k)
        best, best_key = None, (-1, -np.inf)
        for i, j in self._leaders(g, c, w):  # exhaustive over pairs (K is small), the leaders in the old order
            pose, _ = fit_rigid(g[[i, j]], c[[i, j]])
            if self.max_rotation_deg is not None and abs(pose.theta_deg) > self.max_rotation_deg:
                continue
            err = np.hypot(*(c - pose.apply(g)).T)
            inl = err < self.inlier_mm
            key = (int(inl.sum()), float(w[inl].sum() - err[inl].sum()))
            if key > best_key:
                best, best_key = inl, key
        if best is None or best.sum() < self.min_inliers:
            return SolverResult(Pose2D(), float("inf"), best)
        pose, rms = fit_rigid(g[best], c[best], w[best] if self.weighted else None)
        if self.max_rotation_deg is not None and abs(pose.theta_deg) > self.max_rotation_deg:
            return SolverResult(pose, float("inf"), best)  # the refit left the prior: not confident
        return SolverResult(pose, rms, best)

    def _leaders(self, g: np.ndarray, c: np.ndarray, w: np.ndarray) -> list[tuple[int, int]]:
        """The pairs ``(i, j)``, ``i < j``, in the exhaustive loop's order, whose hypothesis may win:
        every pair's two-point fit, inliers and key computed at once (closed form), then those
        within rounding of the best key. :meth:`solve` scores them exactly as one at a time, so it
        picks the same pair (~40x faster for K = 18); with an error within rounding of ``inlier_mm``
        (a count that rounding could change) every pair is scored exactly."""
        i, j = np.triu_indices(len(g), 1)
        keep = np.hypot(*(g[i] - g[j]).T) >= 1e-6
        i, j = i[keep], j[keep]
        if len(i) == 0:
            return []
        ms, md = 0.5 * (g[i] + g[j]), 0.5 * (c[i] + c[j])
        s, d = g[i] - ms, c[i] - md  # the pair's other point is the negative of these
        h00, h01 = 2 * s[:, 0] * d[:, 0], 2 * s[:, 0] * d[:, 1]
        h10, h11 = 2 * s[:, 1] * d[:, 0], 2 * s[:, 1] * d[:, 1]
        th = np.arctan2(h01 - h10, h00 + h11 + 0.0)  # the rotation maximising trace(R h), as fit_rigid's SVD (+0.0: no -pi at h = -0)
        co, si = np.cos(th), np.sin(th)
        t = md - np.stack([co * ms[:, 0] - si * ms[:, 1], si * ms[:, 0] + co * ms[:, 1]], 1)
        px = co[:, None] * g[None, :, 0] - si[:, None] * g[None, :, 1] + t[:, :1]
        pz = si[:, None] * g[None, :, 0] + co[:, None] * g[None, :, 1] + t[:, 1:]
        err = np.hypot(c[None, :, 0] - px, c[None, :, 1] - pz)  # [P, K]
        inl = err < self.inlier_mm
        n = inl.sum(1)
        val = (w[None] * inl).sum(1) - (err * inl).sum(1)
        ok = np.ones(len(i), bool) if self.max_rotation_deg is None else np.abs(np.degrees(th)) <= self.max_rotation_deg + 1e-6
        if not ok.any():
            return []
        if (np.abs(err - self.inlier_mm) < 1e-9).any():  # an error within rounding of inlier_mm: count exactly
            return [(int(a), int(b)) for a, b in zip(i, j)]
        top = n[ok].max()
        lead = ok & (n == top)
        lead &= val >= val[lead].max() - 1e-6
        return [(int(a), int(b)) for a, b in zip(i[lead], j[lead])]
