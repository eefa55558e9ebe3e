"""A lookup-table colour -> surface gradient model (as the GelSight SDKs calibrate).

The colour change ``image - background`` (RGB, levels) is quantised into cubes of ``step`` levels
per channel over ``[lo, lo + n * step)``; each cube that holds calibration pixels stores their mean
slopes ``(gx, gy)`` (mm/mm); every other cube takes its nearest filled cube's (Euclidean in the
quantised colour). It ignores the position and never extrapolates past the calibrated slopes. The
file stores only the filled cubes; the full ``[n^3, 2]`` table is rebuilt once when first used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class LutModel:
    """``cells [M]`` flat cube indices with their mean slopes ``values [M, 2]``."""

    step: float
    lo: float
    n: int
    cells: np.ndarray
    values: np.ndarray

    kind = "lut"

    @classmethod
    def fit(cls, diff: np.ndarray, xy: np.ndarray, grad: np.ndarray, weight: np.ndarray | None = None,
            step: float = 4.0, lo: float = -128.0, n: int = 64) -> "LutModel":
        """Mean slopes ``grad [N, 2]`` per colour cube of ``diff [N, 3]`` (levels); ``xy`` is unused,
        ``weight [N]`` weighs the mean."""
        flat = cls._index(np.asarray(diff, np.float64), step, lo, n)
        wt = np.ones(len(flat)) if weight is None else np.asarray(weight, np.float64)
        cnt = np.bincount(flat, wt, n ** 3)
        cells = np.flatnonzero(cnt > 0)
        sums = np.stack([np.bincount(flat, wt * grad[:, k], n ** 3)[cells] for k in range(2)], 1)
        return cls(float(step), float(lo), int(n), cells, sums / cnt[cells, None])

    @staticmethod
    def _index(diff: np.ndarray, step: float, lo: float, n: int) -> np.ndarray:
        q = np.clip(np.floor((diff - lo) / step), 0, n - 1).astype(np.int64)
        return (q[:, 0] * n + q[:, 1]) * n + q[:, 2]

    def table(self) -> np.ndarray:
        """``[n^3, 2]`` float32: every cube's slopes, the empty ones from their nearest filled cube; cached."""
        if "_table" not in self.__dict__:
            from scipy import ndimage  # import-inside: scipy loads only when a table is built

            n = self.n
            empty = np.ones(n ** 3, bool)
            empty[self.cells] = False
            full = np.zeros((n ** 3, 2), np.float32)
            full[self.cells] = self.values
            _, ind = ndimage.distance_transform_edt(empty.reshape(n, n, n), return_indices=True)
            self.__dict__["_table"] = full[((ind[0] * n + ind[1]) * n + ind[2]).ravel()]
        return self.__dict__["_table"]

    def predict(self, diff: np.ndarray, xy: np.ndarray | None = None) -> np.ndarray:
        """``[N, 2]`` slopes for ``diff [N, 3]`` (levels); ``xy`` is unused."""
        if len(diff) == 0:
            return np.zeros((0, 2))
        return self.table()[self._index(np.asarray(diff, np.float32), self.step, self.lo, self.n)]

    def predict_factored(self, diff: np.ndarray, idx: np.ndarray, h: int, w: int) -> np.ndarray:
        """The slopes at the flat pixel indices ``idx`` of an ``h x w`` frame (as :meth:`PolyModel.predict_factored`)."""
        return self.predict(diff)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "step": self.step, "lo": self.lo, "n": self.n, "cells": self.cells.tolist(),
                "values": np.round(self.values, 6).tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "LutModel":
        step, lo, n = float(d["step"]), float(d["lo"]), int(d["n"])
        cells = np.asarray(d["cells"], dtype=np.int64)
        values = np.asarray(d["values"], dtype=np.float64)
        if not (np.isfinite(step) and step > 0 and np.isfinite(lo) and 2 <= n <= 256):
            raise ValueError(f"a lookup table of step {step}, lo {lo}, n {n} (step > 0, n 2-256)")
        if (cells.ndim != 1 or len(cells) == 0 or values.shape != (len(cells), 2) or not np.all(np.isfinite(values))
                or cells.min() < 0 or cells.max() >= n ** 3 or len(np.unique(cells)) != len(cells)):
            raise ValueError(f"lookup cells of shape {cells.shape} and values of shape {values.shape} "
                             f"(expected M distinct cells in 0..{n ** 3 - 1}, finite values [M, 2])")
        return cls(step, lo, n, cells, values)
