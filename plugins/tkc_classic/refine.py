"""The default refiner (``refiner=direct``): Euclidean direct alignment of the fields -- OpenCV's
ECC for one channel, tkc's inverse-compositional Gauss-Newton for C channels
(:func:`tkc.alignment.refine_scaled`), and for a vector field (the gel's slopes) the same with its
vectors turned by the warp (:func:`tkc.alignment.refine_vector_field`)."""
from __future__ import annotations

import numpy as np

from tkc import alignment as al
from tkc.interfaces import Refiner


class DirectRefiner(Refiner):
    """Sub-pixel Euclidean alignment started at the given warp (no options)."""

    def refine(self, goal: np.ndarray, current: np.ndarray, warp: np.ndarray, scale: int,
               iterations: int = 60, eps: float = 1e-6, blur: int = 1) -> np.ndarray | None:
        if al.vector_pairs(goal):  # the gel's slopes: their components turn with the warp
            return al.refine_vector_field(goal, current, warp, scale, iterations, blur=blur)
        return al.refine_scaled(goal, current, warp, scale, iterations=iterations, eps=eps, blur=blur)
