"""Displacement solvers: keypoint pairs in the gripper plane (mm) -> rigid motion."""
from __future__ import annotations

import numpy as np

from tkc.errors import ConfigError
from tkc.geometry import fit_rigid, fit_two_point
from tkc.interfaces import DisplacementSolver
from tkc.types import Pose2D


class TwoPointSolver(DisplacementSolver):
    """The paper's estimate: the angle between the two keypoints' segments and the shift of
    their midpoint. Needs exactly K = 2 (extra keypoints are an error, not silently dropped)."""

    min_points = 2

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> tuple[Pose2D, float]:
        if len(goal_mm) != 2:
            raise ConfigError(
                f"solver two_point needs exactly 2 keypoints, the demonstration has {len(goal_mm)}; "
                f"use solver=rigid for K >= 2"
            )
        return fit_two_point(goal_mm, current_mm)


class RigidSolver(DisplacementSolver):
    """Least-squares 2-D rigid fit for K >= 2 (no scale, never a reflection).

    Args:
        weighted: weight each pair by its correspondence score.
    """

    min_points = 2

    def __init__(self, weighted: bool = False) -> None:
        self.weighted = bool(weighted)

    def solve(self, goal_mm: np.ndarray, current_mm: np.ndarray, scores: np.ndarray) -> tuple[Pose2D, float]:
        if len(goal_mm) < 2:
            raise ConfigError(f"solver rigid needs at least 2 keypoints, got {len(goal_mm)}")
        return fit_rigid(goal_mm, current_mm, np.asarray(scores) if self.weighted else None)
