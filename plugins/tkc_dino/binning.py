"""The reference's log-binning of dense descriptors, vectorised.

For each cell: the 3x3 neighbourhood (offsets -1, 0, +1) of the map itself, then the 8 cells at
offsets -3, 0, +3 (centre excluded) of its 3x3 average pool (stride 1, ``count_include_pad=False``);
neighbours outside the grid are clamped to the border cell. 17 bins, channel ``bin * C + c``.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

NUM_BINS = 17


def log_bin(x: torch.Tensor) -> torch.Tensor:
    """``[B, C, h, w]`` -> ``[B, 17*C, h, w]`` (6528 channels for C = 384).

    Each level is replicate-padded by its offset once; each bin is one strided copy into the
    preallocated output (identical numbers to the reference's per-cell loop).
    """
    b, c, h, w = x.shape
    out = torch.empty(b, NUM_BINS * c, h, w, dtype=x.dtype, device=x.device)
    levels = ((x, 1), (F.avg_pool2d(x, 3, stride=1, padding=1, count_include_pad=False), 3))
    part = 0
    for level, (m, k) in enumerate(levels):
        padded = F.pad(m, (k, k, k, k), mode="replicate")
        for dy in (-k, 0, k):
            for dx in (-k, 0, k):
                if level and dy == 0 and dx == 0:
                    continue
                out[:, part * c : (part + 1) * c].copy_(padded[:, :, k + dy : k + dy + h, k + dx : k + dx + w])
                part += 1
    return out
