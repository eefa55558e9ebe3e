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
        for i in range(k):  # exhaustive over pairs: K is small (tens at most)
            for j in range(i + 1, k):
                if np.hypot(*(g[i] - g[j])) < 1e-6:
                    continue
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
