"""Dense SIFT descriptors on a regular grid: kornia's DenseSIFTDescriptor, pooled ~4x faster.

kornia pools the angular histograms with a 2-D convolution and then gathers the 4x4 spatial bins
with a dilated 8 -> 128-channel convolution whose kernel is an identity (a reshape). On a CPU both
are slow for these shapes (~90 ms for three 240x320 planes on a 2-core VM). :func:`dense_sift`
keeps kornia's gradient histograms and computes the same pooling as a separable OpenCV filter
(the pooling kernel is an outer product of two triangles) and the gather as strided slices;
the descriptors equal kornia's to float rounding (tests/plugins compare them).
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Sequence

import cv2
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
        pooling: ``"opencv"`` (:func:`dense_sift`, ~4x faster on a CPU) or ``"kornia"`` (kornia's
            own convolutions: the reference, and what round 1 ran); equal to float rounding.
    """

    @checked("descriptor")
    def __init__(self, bin_size: Annotated[int, Range(ge=1, le=32)] = 6, stride: Annotated[int, Range(ge=1, le=64)] = 4,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.0, channels: Literal["gray", "rgb"] = "rgb",
                 pooling: Literal["opencv", "kornia"] = "opencv") -> None:
        self.channels, self.pooling = channels, pooling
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
            k = int(2 * round(3 * self.blur_sigma) + 1)
            if self.pooling == "kornia":
                import kornia

                planes = kornia.filters.gaussian_blur2d(planes, (k, k), (self.blur_sigma, self.blur_sigma))
            else:  # the same kernel and reflect-101 border, ~5x faster
                src = planes.reshape(-1, *planes.shape[-2:]).numpy()
                planes = torch.from_numpy(np.stack([
                    cv2.GaussianBlur(np.ascontiguousarray(p), (k, k), self.blur_sigma, borderType=cv2.BORDER_REFLECT_101)
                    for p in src]))[:, None]
        desc = dense_sift(self.sift, planes) if self.pooling == "opencv" else self.sift(planes)  # [B*P, 128, h, w]
        desc = desc.reshape(x.shape[0], -1, *desc.shape[-2:])  # [B, 128*P, h, w]
        h, w = desc.shape[-2:]
        # output cell i covers input [s*i - half, s*i - half + extent): centre at s*i (+0.5 for even extents)
        off = (self.bin_size * 3) / 2 - self.half
        u = torch.arange(w, dtype=torch.float32) * self.stride + off
        v = torch.arange(h, dtype=torch.float32) * self.stride + off
        H, W = x.shape[-2:]
        return [DenseDescriptors(d, u, v, (int(H), int(W)), image=np.asarray(im)) for d, im in zip(desc, images)]


def gradient_histograms(sift: DenseSIFTDescriptor, planes: torch.Tensor) -> torch.Tensor:
    """``sift.get_gradient_histograms(planes)`` (``[N, 1, H, W]`` -> ``[N, A, H, W]`` float32), equal
    to it bit for bit and ~1.5x faster on a CPU: each pixel votes into two adjacent angle bins, so each bin
    holds at most one vote, which is written (``scatter_``) instead of added to zero (``scatter_add_``)."""
    from kornia.feature.siftdesc import _exact_first_order_gradient, _gradient_magnitude_orientation

    a = int(sift.num_ang_bins)
    g = _exact_first_order_gradient(planes, "diff")
    mag, ori = _gradient_magnitude_orientation(g[:, :, 0], g[:, :, 1], sift.eps)  # [N, 1, H, W] each
    o_big = float(a) * ori / (2.0 * math.pi)  # kornia's binning, operation for operation
    bo0 = torch.floor(o_big)
    w1 = o_big - bo0
    bo0 = bo0 % a
    bo1 = (bo0 + 1) % a
    w0 = (1.0 - w1) * mag
    w1 = w1 * mag
    hist = mag.new_zeros(mag.shape[0], a, *mag.shape[-2:])
    hist.scatter_(1, bo0.long(), w0)  # 0 + w0 == w0: the same values as scatter_add_
    hist.scatter_(1, bo1.long(), w1)  # bo1 != bo0 for every pixel
    return hist.float().contiguous()


def dense_sift(sift: DenseSIFTDescriptor, planes: torch.Tensor) -> torch.Tensor:
    """``sift(planes)`` (``[N, 1, H, W]`` float32 -> ``[N, A * S * S, h, w]``, RootSIFT) with the
    spatial pooling done by OpenCV and strided slices; equal to kornia's result to float rounding.

    The normalisation is kornia's (L2, clip at ``clipval``, L2, then RootSIFT's L1 and square
    root) with the second L2 step folded into the L1 one (``l1(l2(c)) == l1(c)``).
    """
    a, nb, bs, st, pad = sift.num_ang_bins, sift.num_spatial_bins, sift.spatial_bin_size, sift.stride, sift.pad
    hist = gradient_histograms(sift, planes)  # [N, A, H, W]
    n, _, hh, ww = hist.shape
    half_k = bs / 2.0  # kornia's pooling kernel: outer(tri, tri) / half_k^2, centred at bs // 2
    tri = ((half_k - np.abs(np.arange(bs) + 0.5 - half_k)) / half_k).astype(np.float32)
    c = bs // 2
    ph, pw = hh + (bs + 1) % 2, ww + (bs + 1) % 2  # the 2-D convolution's output size (padding bs // 2)
    pooled = np.zeros((n, a, ph + 2 * pad, pw + 2 * pad), np.float32)  # zero-padded for the gather
    src = hist.reshape(n * a, hh, ww).numpy()
    for i in range(n * a):  # correlate with the kernel anchored at its first tap, on a zero-padded map
        p = cv2.copyMakeBorder(src[i], c, bs, c, bs, cv2.BORDER_CONSTANT, value=0)
        out = cv2.sepFilter2D(p, cv2.CV_32F, tri, tri, anchor=(0, 0), borderType=cv2.BORDER_CONSTANT)
        pooled[i // a, i % a, pad:pad + ph, pad:pad + pw] = out[:ph, :pw]
    hp, wp = pooled.shape[-2:]
    span = (nb - 1) * bs
    ho, wo = (hp - span - 1) // st + 1, (wp - span - 1) // st + 1
    if ho < 1 or wo < 1:
        raise RuntimeError(f"image {hh}x{ww} is too small for dense SIFT with bin size {bs}")
    d = np.empty((n, a, nb * nb, ho, wo), np.float32)  # channel a * S * S + ky * S + kx, as kornia's
    for ky in range(nb):
        for kx in range(nb):
            d[:, :, ky * nb + kx] = pooled[:, :, bs * ky: bs * ky + st * (ho - 1) + 1: st,
                                           bs * kx: bs * kx + st * (wo - 1) + 1: st]
    d = d.reshape(n, a * nb * nb, ho * wo)
    norm = np.sqrt(np.einsum("nck,nck->nk", d, d))
    d *= (1.0 / np.maximum(norm, 1e-12))[:, None]  # a zero histogram stays zero
    np.minimum(d, float(sift.clipval), out=d)  # histograms are >= 0: clamp(0, clipval)
    if sift.rootsift:
        d /= np.maximum(d.sum(axis=1), 1e-12)[:, None]
        d += sift.eps
        np.sqrt(d, out=d)
    else:
        d *= (1.0 / np.maximum(np.sqrt(np.einsum("nck,nck->nk", d, d)), 1e-12))[:, None]
    return torch.from_numpy(d.reshape(n, a * nb * nb, ho, wo))
