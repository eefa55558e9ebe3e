"""A small dense descriptor: soft histograms of gradient orientation pooled over a cell."""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from tkc.interfaces import DescriptorModel
from tkc.types import DenseDescriptors, Image


class GradientDescriptor(DescriptorModel):
    """Args: cell_px (pooling window, px), bins (orientations), stride (grid spacing, px)."""

    def __init__(self, cell_px: int = 8, bins: int = 8, stride: int = 4) -> None:
        self.cell, self.bins, self.stride = int(cell_px), int(bins), int(stride)

    @torch.inference_mode()
    def describe(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        x = torch.from_numpy(np.stack(images)).float().permute(0, 3, 1, 2) / 255.0  # [B, 3, H, W]
        g = x.mean(1, keepdim=True)
        gx = F.pad(g[..., :, 2:] - g[..., :, :-2], (1, 1, 0, 0), mode="replicate")
        gy = F.pad(g[..., 2:, :] - g[..., :-2, :], (0, 0, 1, 1), mode="replicate")
        mag, ang = torch.hypot(gx, gy), torch.atan2(gy, gx)
        centres = torch.linspace(-np.pi, np.pi, self.bins + 1)[:-1].view(1, -1, 1, 1)
        w = torch.cos(ang - centres).clamp(min=0) ** 4 * mag  # [B, bins, H, W]
        pooled = F.avg_pool2d(w, self.cell, stride=self.stride)  # [B, bins, h, w]
        h, wd = pooled.shape[-2:]
        off = (self.cell - 1) / 2
        u = torch.arange(wd, dtype=torch.float32) * self.stride + off
        v = torch.arange(h, dtype=torch.float32) * self.stride + off
        H, W = x.shape[-2:]
        return [DenseDescriptors(d, u, v, (H, W), image=im) for d, im in zip(pooled, images)]
