"""``ncc``: normalised raw patches. With ``correspondence=argmax`` the cosine of two descriptors
is the normalised cross-correlation of the patches, i.e. classic template matching."""
from __future__ import annotations

from typing import Annotated, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from tkc.errors import ConfigError
from tkc.images import images_to_tensor
from tkc.interfaces import DescriptorModel
from tkc.settings import Range, checked
from tkc.types import DenseDescriptors, Image


class NccDescriptor(DescriptorModel):
    """Mean-centred, L2-normalised ``patch x patch`` pixel patches every ``stride`` px.

    Args:
        patch: patch side in pixels (odd); a descriptor has ``patch**2`` (gray) or ``3 * patch**2``
            (colour) entries.
        stride: grid spacing in pixels; grid pixel ``(u, v) = (stride*ix, stride*iy)``.
        blur_sigma: Gaussian pre-blur in pixels (0 = none).
        color: use the three RGB channels instead of gray.
    """

    @checked("descriptor")
    def __init__(self, patch: Annotated[int, Range(ge=3, le=99)] = 15, stride: Annotated[int, Range(ge=1, le=64)] = 4,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.0, color: bool = False) -> None:
        if patch % 2 == 0:
            raise ConfigError(f"descriptor.patch must be an odd number >= 3, got {patch}")
        self.patch, self.stride, self.blur_sigma, self.color = int(patch), int(stride), float(blur_sigma), bool(color)

    @torch.inference_mode()
    def describe(self, images: Sequence[Image]) -> list[DenseDescriptors]:
        x = images_to_tensor(images)
        if not self.color:
            x = (0.299 * x[:, 0] + 0.587 * x[:, 1] + 0.114 * x[:, 2])[:, None]
        if self.blur_sigma > 0:
            r = max(1, int(3 * self.blur_sigma))
            t = torch.arange(-r, r + 1, dtype=torch.float32)
            k = torch.exp(-0.5 * (t / self.blur_sigma) ** 2)
            k = (k / k.sum())
            c = x.shape[1]
            x = F.conv2d(F.pad(x, (r, r, 0, 0), mode="replicate"), k.view(1, 1, 1, -1).repeat(c, 1, 1, 1), groups=c)
            x = F.conv2d(F.pad(x, (0, 0, r, r), mode="replicate"), k.view(1, 1, -1, 1).repeat(c, 1, 1, 1), groups=c)
        b, c, H, W = x.shape
        half = self.patch // 2
        xp = F.pad(x, (half, half, half, half), mode="reflect")
        cols = F.unfold(xp, kernel_size=self.patch, stride=self.stride)  # [B, c*p*p, L]
        h = (H - 1) // self.stride + 1
        w = (W - 1) // self.stride + 1
        cols = cols - cols.mean(dim=1, keepdim=True)
        cols = F.normalize(cols, dim=1, eps=1e-6)
        desc = cols.reshape(b, -1, h, w)
        u = torch.arange(w, dtype=torch.float32) * self.stride
        v = torch.arange(h, dtype=torch.float32) * self.stride
        return [DenseDescriptors(d, u, v, (int(H), int(W)), image=np.asarray(im)) for d, im in zip(desc, images)]
