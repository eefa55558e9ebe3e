"""The default refiner (``refiner=direct``): Euclidean direct alignment of the fields by the goal's
cached inverse-compositional Gauss-Newton aligner (:func:`tkc.alignment.refine_scaled`,
:class:`tkc.alignment.GoalAligner`), for one or C channels, and for a vector field (the gel's
slopes) with its vectors turned by the warp."""
from __future__ import annotations

import numpy as np

from tkc import alignment as al
from tkc.interfaces import Refiner


class DirectRefiner(Refiner):
    """Sub-pixel Euclidean alignment started at the given warp (no options)."""

    def refine(self, goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int,
               iterations: int = 60, eps: float = 1e-6, blur: int = 1) -> np.ndarray | None:
        return al.refine_scaled(goal, current, warp, scale, iterations=iterations, eps=eps, blur=blur)
