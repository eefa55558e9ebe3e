"""The reference's log-binning of dense descriptors, vectorised.

For each cell: the 3x3 neighbourhood (offsets -1, 0, +1) of the map itself, then the 8 cells at
offsets -3, 0, +3 (centre excluded) of its 3x3 average pool (stride 1, ``count_include_pad=False``);
neighbours outside the grid are clamped to the border cell. 17 bins, channel ``bin * C + c``.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

NUM_BINS = 17


def _offsets(level: int) -> list[tuple[int, int]]:
    k = 3**level
    return [(dy, dx) for dy in (-k, 0, k) for dx in (-k, 0, k) if level == 0 or (dy, dx) != (0, 0)]


def log_bin(x: torch.Tensor) -> torch.Tensor:
    """``[B, C, h, w]`` -> ``[B, 17*C, h, w]`` (6528 channels for C = 384)."""
    _, _, h, w = x.shape
    levels = [x, F.avg_pool2d(x, 3, stride=1, padding=1, count_include_pad=False)]
    parts = []
    rows = torch.arange(h, device=x.device)
    cols = torch.arange(w, device=x.device)
    for level, m in enumerate(levels):
        for dy, dx in _offsets(level):
            iy = (rows + dy).clamp_(0, h - 1)
            ix = (cols + dx).clamp_(0, w - 1)
            parts.append(m.index_select(2, iy).index_select(3, ix))
    return torch.cat(parts, dim=1)
