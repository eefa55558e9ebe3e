"""A robust displacement solver: least squares, then drop the worst pair while it is an outlier."""
from __future__ import annotations

import numpy as np

from tkc.geometry import fit_rigid
from tkc.interfaces import DisplacementSolver
from tkc.types import Pose2D, SolverResult


class TrimmedSolver(DisplacementSolver):
    """Args: inlier_mm (a pair farther than this from the fit is an outlier, mm), min_inliers
    (fewest pairs a fit may keep; fewer means no fit: rms = inf)."""

    min_points = 2

    def __init__(self, inlier_mm: float = 0.4, min_inliers: int = 3) -> None:
        self.inlier_mm, self.min_inliers = float(inlier_mm), int(min_inliers)

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> SolverResult:
        """``current_mm ~ T.apply(goal_mm)`` from ``[K, 2]`` pairs (mm): ``SolverResult(T, rms_mm, inliers [K])``."""
        g, c = np.asarray(goal_mm, float), np.asarray(current_mm, float)
        keep = np.ones(len(g), bool)
        while True:
            pose, rms = fit_rigid(g[keep], c[keep])
            err = np.where(keep, np.hypot(*(c - pose.apply(g)).T), -1.0)
            worst = int(np.argmax(err))
            if err[worst] <= self.inlier_mm or keep.sum() <= self.min_inliers:
                break
            keep[worst] = False  # the worst pair bends the fit most: refit without it
        if keep.sum() < min(self.min_inliers, len(g)) or err.max() > self.inlier_mm:
            return SolverResult(Pose2D(), float("inf"), keep)  # no consensus: the pipeline refuses the step
        return SolverResult(pose, rms, keep)
