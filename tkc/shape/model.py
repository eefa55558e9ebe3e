"""The colour -> surface gradient model: a polynomial regression, fitted by ridge least squares.

Inputs per pixel: the colour change ``d = (image - background) / 64`` (RGB) and the normalised
position ``(x, y)`` in [-1, 1] (the LEDs light the gel unevenly). Features: every monomial of
``d`` up to ``colour_degree`` (the constant included) times every monomial of ``(x, y)`` up to
``position_degree``. Outputs: the slopes ``(gx, gy) = (dh/du, dh/dv)`` (mm of height per mm
along u and v; ``h`` positive into the gel).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations_with_replacement

import numpy as np

COLOUR_SCALE = 64.0
#: pixels per matrix product in :meth:`PolyModel.predict_factored` (20 x 20 x 512 stays below
#: OpenBLAS's threading threshold).
GEMM_BLOCK = 512


def _monomials(n_vars: int, degree: int) -> list[tuple[int, ...]]:
    out: list[tuple[int, ...]] = [()]
    for k in range(1, degree + 1):
        out += list(combinations_with_replacement(range(n_vars), k))
    return out


def _products(x: np.ndarray, degree: int) -> np.ndarray:
    """``[N, M]``: every monomial of the columns of ``x [N, V]`` up to ``degree`` (the order of
    :func:`_monomials`), each from the one of degree one lower."""
    done: dict[tuple[int, ...], np.ndarray] = {(): np.ones(len(x), dtype=x.dtype)}
    for m in _monomials(x.shape[1], degree)[1:]:
        done[m] = done[m[:-1]] * x[:, m[-1]]
    return np.stack(list(done.values()), 1)


def features(diff: np.ndarray, xy: np.ndarray, colour_degree: int, position_degree: int) -> np.ndarray:
    """``[N, F]`` float64 features of colour changes ``diff [N, 3]`` (levels) at positions ``xy [N, 2]``."""
    d = np.asarray(diff, dtype=np.float64) / COLOUR_SCALE
    xy = np.asarray(xy, dtype=np.float64)
    cols = _products(d, colour_degree)
    pos = _products(xy, position_degree)
    return (pos[:, :, None] * cols[:, None, :]).reshape(len(d), -1)


def positions(h: int, w: int) -> np.ndarray:
    """Normalised ``(x, y)`` ``[H*W, 2]`` of every pixel (row-major)."""
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.stack([(2 * uu / max(w - 1, 1) - 1).ravel(), (2 * vv / max(h - 1, 1) - 1).ravel()], 1)


@dataclass
class PolyModel:
    """``coef [F, 2]``: features -> (gx, gy)."""

    colour_degree: int
    position_degree: int
    coef: np.ndarray

    kind = "poly"

    @classmethod
    def fit(cls, diff: np.ndarray, xy: np.ndarray, grad: np.ndarray, weight: np.ndarray | None = None,
            colour_degree: int = 3, position_degree: int = 3, ridge: float = 1e-4) -> "PolyModel":
        f = features(diff, xy, colour_degree, position_degree)
        wt = np.ones(len(f)) if weight is None else np.asarray(weight, dtype=np.float64)
        fw = f * wt[:, None]
        a = fw.T @ f + ridge * len(f) * np.eye(f.shape[1])
        b = fw.T @ np.asarray(grad, dtype=np.float64)
        return cls(colour_degree, position_degree, np.linalg.solve(a, b))

    def predict(self, diff: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """``[N, 2]`` slopes for ``diff [N, 3]`` (levels) at ``xy [N, 2]``."""
        if len(diff) == 0:
            return np.zeros((0, 2))
        return features(diff, xy, self.colour_degree, self.position_degree) @ self.coef

    def pixel_coefficients(self, h: int, w: int) -> np.ndarray:
        """``[H*W, C, 2]`` float32: the position part of the model evaluated at every pixel (C colour
        monomials), so that a frame costs only its colour monomials (:meth:`predict_frame`); cached."""
        key = (h, w)
        cache = self.__dict__.setdefault("_pixel_coef", {})
        if key not in cache:
            xy = positions(h, w)
            nc = len(_monomials(3, self.colour_degree))
            pos = _products(xy, self.position_degree)  # [N, P]
            coef = self.coef.reshape(pos.shape[1], nc, 2)
            cache[key] = np.einsum("np,pck->nck", pos, coef, optimize=True).astype(np.float32)
        return cache[key]

    def predict_frame(self, diff: np.ndarray, idx: np.ndarray, h: int, w: int) -> np.ndarray:
        """``[len(idx), 2]`` slopes at the flat pixel indices ``idx`` of an ``h x w`` frame whose
        colour changes there are ``diff [len(idx), 3]`` (same result as :meth:`predict`)."""
        d = np.asarray(diff, dtype=np.float32) / COLOUR_SCALE
        mono = _products(d, self.colour_degree)  # [n, C]
        coef = self.pixel_coefficients(h, w)
        if len(idx) == h * w:
            return np.einsum("nc,nck->nk", mono, coef)
        return np.einsum("nc,nck->nk", mono, coef[idx])

    def position_terms(self, h: int, w: int) -> np.ndarray:
        """``[P, H*W]`` float32: the P position monomials of every pixel of an ``h x w`` frame; cached."""
        cache = self.__dict__.setdefault("_pos_terms", {})
        if (h, w) not in cache:
            cache[(h, w)] = np.ascontiguousarray(_products(positions(h, w), self.position_degree).T, dtype=np.float32)
        return cache[(h, w)]

    def predict_factored(self, diff: np.ndarray, idx: np.ndarray, h: int, w: int) -> np.ndarray:
        """:meth:`predict_frame` factorised (float32, equal to 1e-5): the C colour monomials of
        each pixel times the coefficients (one ``[2P, C] @ [C, n]`` product), then a dot with the
        pixel's P position monomials; several times faster than gathering per-pixel ``[C, 2]`` tables."""
        d = np.ascontiguousarray(np.asarray(diff, dtype=np.float32).T) / np.float32(COLOUR_SCALE)  # [3, n]
        monos = _monomials(3, self.colour_degree)
        row = {m: i for i, m in enumerate(monos)}
        mono = np.empty((len(monos), d.shape[1]), np.float32)  # [C, n], each from the one of degree one lower
        mono[0] = 1.0
        for i, m in enumerate(monos[1:], 1):
            np.multiply(mono[row[m[:-1]]], d[m[-1]], out=mono[i])
        npos = len(_monomials(2, self.position_degree))
        if "_coef_kp" not in self.__dict__:  # [2 * P, C]: row k * P + p
            c = self.coef.reshape(npos, len(monos), 2).transpose(2, 0, 1)
            self.__dict__["_coef_kp"] = np.ascontiguousarray(c.reshape(2 * npos, len(monos)), dtype=np.float32)
        coef = self.__dict__["_coef_kp"]
        a = np.empty((2 * npos, d.shape[1]), np.float32)
        # in blocks small enough for OpenBLAS to stay on one thread: a threaded sgemm this small
        # stalls 20-40x on a loaded CPU (measured: 30-40 ms against 1 ms)
        for i in range(0, d.shape[1], GEMM_BLOCK):
            np.matmul(coef, mono[:, i:i + GEMM_BLOCK], out=a[:, i:i + GEMM_BLOCK])
        pos = self.position_terms(h, w)
        pos = pos if len(idx) == h * w else pos[:, idx]
        return np.stack([np.einsum("pn,pn->n", a[:npos], pos), np.einsum("pn,pn->n", a[npos:], pos)], 1)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "colour_degree": self.colour_degree, "position_degree": self.position_degree,
                "coef": np.round(self.coef, 8).tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "PolyModel":
        cd, pd = int(d["colour_degree"]), int(d["position_degree"])
        coef = np.asarray(d["coef"], dtype=np.float64)
        n = len(_monomials(3, cd)) * len(_monomials(2, pd))
        if coef.shape != (n, 2) or not np.all(np.isfinite(coef)):
            raise ValueError(f"coefficients of shape {coef.shape} (expected {(n, 2)}, finite)")
        return cls(cd, pd, coef)
