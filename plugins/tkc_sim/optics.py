"""A simple GelSight-like optical model: gel indentation -> shaded RGB over a vignetted background.

Contract kept by any renderer of this package: ``Renderer(image_size, mm_per_px, **opts)`` and
``render(indent_mm: [H, W] tensor, rng) -> uint8 [H, W, 3] RGB``.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def _gauss_kernel(sigma_px: float) -> torch.Tensor:
    r = max(1, int(3 * sigma_px))
    x = torch.arange(-r, r + 1, dtype=torch.float32)
    k = torch.exp(-0.5 * (x / sigma_px) ** 2)
    return k / k.sum()


def blur(img: torch.Tensor, sigma_px: float) -> torch.Tensor:
    """Separable Gaussian blur of ``[H, W]`` with replicate padding."""
    if sigma_px <= 0:
        return img
    k = _gauss_kernel(sigma_px)
    r = len(k) // 2
    x = img[None, None]
    x = F.conv2d(F.pad(x, (r, r, 0, 0), mode="replicate"), k.view(1, 1, 1, -1))
    x = F.conv2d(F.pad(x, (0, 0, r, r), mode="replicate"), k.view(1, 1, -1, 1))
    return x[0, 0]


class Renderer:
    """Shade the gel's slopes with three coloured lights over a mauve-to-teal vignette.

    Args:
        image_size: ``(H, W)`` pixels.
        mm_per_px: ``(su, sv)``.
        gel_sigma_mm: blur of the indentation (gel elasticity), mm.
        gain: colour levels per unit slope.
        noise_std: per-pixel Gaussian noise, levels.
    """

    def __init__(self, image_size=(240, 320), mm_per_px=(0.0634, 0.0634), gel_sigma_mm: float = 0.12,
                 gain: float = 160.0, noise_std: float = 1.0) -> None:
        self.h, self.w = int(image_size[0]), int(image_size[1])
        self.su, self.sv = float(mm_per_px[0]), float(mm_per_px[1])
        self.gel_sigma_px = gel_sigma_mm / self.su
        self.gain, self.noise_std = float(gain), float(noise_std)
        yy, xx = torch.meshgrid(torch.linspace(-1, 1, self.h), torch.linspace(-1, 1, self.w), indexing="ij")
        rad = (xx**2 + yy**2).clamp(max=2.0) / 2.0
        centre = torch.tensor([130.0, 111.0, 144.0])
        corner = torch.tensor([36.0, 77.0, 74.0])
        self.background = centre + (corner - centre) * rad[..., None]  # [H, W, 3]
        # light directions (image axes) and their colours
        self.lights = [((1.0, 0.0), torch.tensor([1.0, 0.15, -0.2])),
                       ((-0.5, 0.87), torch.tensor([-0.2, 0.6, 0.2])),
                       ((-0.5, -0.87), torch.tensor([-0.1, 0.2, 0.9]))]

    def render(self, indent_mm: torch.Tensor, rng: np.random.Generator) -> np.ndarray:
        d = blur(indent_mm.float(), self.gel_sigma_px)
        gy, gx = torch.gradient(d, spacing=(self.sv, self.su))
        img = self.background.clone()
        for (lx, ly), col in self.lights:
            img += self.gain * (gx * lx + gy * ly)[..., None] * col
        noise = torch.from_numpy(rng.normal(0.0, self.noise_std, size=img.shape).astype(np.float32))
        return (img + noise).clamp(0, 255).round().to(torch.uint8).numpy()
