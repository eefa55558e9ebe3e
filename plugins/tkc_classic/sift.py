"""Dense SIFT descriptors on a regular grid (kornia's DenseSIFTDescriptor)."""
from __future__ import annotations

from typing import Annotated, Literal, Sequence

import numpy as np
import torch
from kornia.feature import DenseSIFTDescriptor

from tkc.settings import Range, checked
from tkc.images import images_to_tensor
from tkc.interfaces import DescriptorModel
from tkc.types import DenseDescriptors, Image


class DenseSift(DescriptorModel):
    """128-d RootSIFT on a grid every ``stride`` px; each descriptor covers a square of
    ``4 * bin_size`` px centred on its grid pixel.

    Args:
        bin_size: spatial bin size in pixels (the patch is 4x4 bins).
        stride: grid spacing in pixels.
        blur_sigma: Gaussian pre-blur in pixels (0 = none); suppresses gel texture noise.
        channels: ``"gray"`` (128-d) or ``"rgb"`` (one descriptor per colour channel, 384-d:
            a GelSight slope lights one channel and darkens another, which grey can cancel).
    """

    @checked("descriptor")
    def __init__(self, bin_size: Annotated[int, Range(ge=1, le=32)] = 6, stride: Annotated[int, Range(ge=1, le=64)] = 4,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.0, channels: Literal["gray", "rgb"] = "rgb") -> None:
        self.channels = channels
        self.bin_size, self.stride, self.blur_sigma = int(bin_size), int(stride), float(blur_sigma)
        extent = self.bin_size * 3 + 1  # 4 bins, dilated by bin_size
        self.half = extent // 2
        self.sift = DenseSIFTDescriptor(spatial_bin_size=self.bin_size, stride=self.stride, padding=self.half)

    @torch.inference_mode()
    def describe(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        x = images_to_tensor(images)
        if self.channels == "gray":
            planes = (0.299 * x[:, 0] + 0.587 * x[:, 1] + 0.114 * x[:, 2])[:, None]  # [B, 1, H, W]
        else:
            planes = x.reshape(-1, 1, *x.shape[-2:])  # [B*3, 1, H, W]
        if self.blur_sigma > 0:
            import kornia

            k = int(2 * round(3 * self.blur_sigma) + 1)
            planes = kornia.filters.gaussian_blur2d(planes, (k, k), (self.blur_sigma, self.blur_sigma))
        desc = self.sift(planes)  # [B*P, 128, h, w]
        desc = desc.reshape(x.shape[0], -1, *desc.shape[-2:])  # [B, 128*P, h, w]
        h, w = desc.shape[-2:]
        # output cell i covers input [s*i - half, s*i - half + extent): centre at s*i (+0.5 for even extents)
        off = (self.bin_size * 3) / 2 - self.half
        u = torch.arange(w, dtype=torch.float32) * self.stride + off
        v = torch.arange(h, dtype=torch.float32) * self.stride + off
        H, W = x.shape[-2:]
        return [DenseDescriptors(d, u, v, (int(H), int(W)), image=np.asarray(im)) for d, im in zip(desc, images)]
