"""The reference's log-binning of dense descriptors, vectorised, and kept factorised.

For each cell: the 3x3 neighbourhood (offsets -1, 0, +1) of the map itself, then the 8 cells at
offsets -3, 0, +3 (centre excluded) of its 3x3 average pool (stride 1, ``count_include_pad=False``);
neighbours outside the grid are clamped to the border cell. 17 bins, channel ``bin * C + c``.

A binned descriptor is a concatenation of 17 shifted copies of two ``C``-channel maps, so its dot
product with a query is the sum of 17 shifted ``C``-channel score maps and its length the sum of
17 shifted squared-length maps. :class:`LogBinnedDescriptors` uses that: the ``17*C``-channel map
(105 MB per 240x320 image for ViT-S) is never built unless someone reads ``.desc``.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from tkc.types import DenseDescriptors, Image

NUM_BINS = 17
#: ``(level, dy, dx)`` of each bin, in the reference's channel order.
BINS: tuple[tuple[int, int, int], ...] = tuple(
    (level, dy, dx)
    for level, k in ((0, 1), (1, 3))
    for dy in (-k, 0, k)
    for dx in (-k, 0, k)
    if not (level and dy == 0 and dx == 0)
)
_PAD = (1, 3)  # largest offset per level
#: indices into BINS of each level's bins
_LEVEL_BINS: tuple[list[int], ...] = tuple([i for i, bn in enumerate(BINS) if bn[0] == level] for level in (0, 1))


def pooled(x: torch.Tensor) -> torch.Tensor:
    """The reference's level 1: 3x3 average pool, stride 1, ``count_include_pad=False``.

    ``[B, C, h, w]`` -> ``[B, C, h, w]``. Run channels-last (about 10x faster on CPU than the
    planar kernel for a 384x55x73 map, identical numbers).
    """
    y = F.avg_pool2d(x.contiguous(memory_format=torch.channels_last), 3, stride=1, padding=1, count_include_pad=False)
    return y.contiguous()


def log_bin(x: torch.Tensor, level1: torch.Tensor | None = None) -> torch.Tensor:
    """``[B, C, h, w]`` -> ``[B, 17*C, h, w]`` (6528 channels for C = 384).

    Each level is replicate-padded by its offset once; each bin is one strided copy into the
    preallocated output (identical numbers to the reference's per-cell loop). ``level1`` is
    ``pooled(x)`` if already computed.
    """
    b, c, h, w = x.shape
    out = torch.empty(b, NUM_BINS * c, h, w, dtype=x.dtype, device=x.device)
    padded = [F.pad(m, (k, k, k, k), mode="replicate") for m, k in zip((x, pooled(x) if level1 is None else level1), _PAD)]
    for part, (level, dy, dx) in enumerate(BINS):
        k = _PAD[level]
        out[:, part * c : (part + 1) * c].copy_(padded[level][:, :, k + dy : k + dy + h, k + dx : k + dx + w])
    return out


def _shift_sum(maps: torch.Tensor) -> torch.Tensor:
    """``[N, 17, h, w]`` per-bin maps -> ``[N, h, w]``: sum over bins of each map read at the bin's
    clamped offset (cell ``(y, x)`` of bin ``b`` reads ``maps[:, b, clamp(y+dy), clamp(x+dx)]``)."""
    n, _, h, w = maps.shape
    out = torch.zeros(n, h, w, dtype=maps.dtype, device=maps.device)
    for level, k in enumerate(_PAD):
        idx = _LEVEL_BINS[level]
        padded = F.pad(maps[:, idx], (k, k, k, k), mode="replicate")
        for j, i in enumerate(idx):
            _, dy, dx = BINS[i]
            out += padded[:, j, k + dy : k + dy + h, k + dx : k + dx + w]
    return out


class LogBinnedDescriptors(DenseDescriptors):
    """Log-binned dense descriptors held as their two ``C``-channel levels.

    Behaves as a :class:`DenseDescriptors` whose ``desc`` is ``log_bin(base)`` ``[17*C, h, w]``;
    :meth:`dot`, :meth:`norms` and :meth:`at` work on the levels (17x less memory traffic), and
    ``desc`` is built (and kept) only when read.

    Args:
        base: ``[C, h, w]`` float32 level 0 (the facet map).
        u, v, image_size, image: as in :class:`DenseDescriptors`.
    """

    def __init__(self, base: torch.Tensor, u: torch.Tensor, v: torch.Tensor, image_size: tuple[int, int],
                 image: Image | None = None) -> None:
        self.levels = (base, pooled(base[None])[0])
        self.u, self.v, self.image_size, self.image = u, v, image_size, image
        self._desc: torch.Tensor | None = None
        self._norms: torch.Tensor | None = None

    @property
    def desc(self) -> torch.Tensor:  # type: ignore[override]
        if self._desc is None:
            self._desc = log_bin(self.levels[0][None], self.levels[1][None])[0]
        return self._desc

    @property
    def channels(self) -> int:
        return NUM_BINS * int(self.levels[0].shape[0])

    @property
    def grid_shape(self) -> tuple[int, int]:
        return int(self.levels[0].shape[1]), int(self.levels[0].shape[2])

    def at(self, uv: np.ndarray) -> torch.Tensor:
        """Binned descriptors ``[K, 17*C]`` of the cells nearest to pixels ``uv`` ``[K, 2]``."""
        iy, ix = self.nearest_cell(uv)
        h, w = self.grid_shape
        parts = [
            self.levels[level][:, torch.as_tensor(np.clip(iy + dy, 0, h - 1)), torch.as_tensor(np.clip(ix + dx, 0, w - 1))]
            for level, dy, dx in BINS
        ]
        return torch.cat(parts, dim=0).T

    def dot(self, queries: torch.Tensor) -> torch.Tensor:
        """``[K, 17*C]`` queries -> ``[K, h*w]`` float32 dot products with every binned cell."""
        c, h, w = self.levels[0].shape
        q = queries.to(device=self.levels[0].device, dtype=torch.float32).reshape(-1, NUM_BINS, c)
        k = q.shape[0]
        scores = torch.empty(k, NUM_BINS, h * w, dtype=torch.float32, device=q.device)
        for level, idx in enumerate(_LEVEL_BINS):
            scores[:, idx] = (q[:, idx].reshape(-1, c) @ self.levels[level].reshape(c, h * w)).reshape(k, len(idx), -1)
        return _shift_sum(scores.reshape(k, NUM_BINS, h, w)).reshape(k, h * w)

    def norms(self) -> torch.Tensor:
        """``[h*w]`` binned descriptor lengths, computed once from the levels' squared lengths."""
        if self._norms is None:
            c, h, w = self.levels[0].shape
            sq = torch.stack([(m.float() ** 2).sum(0) for m in self.levels])  # [2, h, w]
            per_bin = sq[[bn[0] for bn in BINS]][None]  # [1, 17, h, w]
            self._norms = _shift_sum(per_bin).reshape(h * w).sqrt().clamp_min(1e-12)
        return self._norms

    def __repr__(self) -> str:
        c, h, w = self.levels[0].shape
        return f"LogBinnedDescriptors({NUM_BINS}x{c} channels on a {h}x{w} grid, image_size={self.image_size})"
