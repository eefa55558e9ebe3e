"""The reference's image preprocessing and the patch -> sensor-pixel mapping.

Short side to ``load_size`` with PIL LANCZOS, long side ``int(load_size * long / short)``
(truncated: 240x320 -> 224x298), then ``/255`` and ImageNet normalisation.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from PIL import Image as PILImage

from tkc.errors import InputError

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def resized_size(height: int, width: int, load_size: int | None) -> tuple[int, int]:
    """``(H', W')`` the reference resizes an ``height x width`` image to."""
    if load_size is None:
        return height, width
    short, long = (width, height) if width <= height else (height, width)
    new_long = int(load_size * long / short)
    return (new_long, load_size) if width <= height else (load_size, new_long)


def check_image(image: object, index: int = 0) -> np.ndarray:
    """The image as uint8 ``[H, W, 3]``; a clear InputError otherwise."""
    if not isinstance(image, np.ndarray):
        raise InputError(f"image {index} is a {type(image).__name__}, expected a numpy uint8 [H, W, 3] RGB array")
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(
            f"image {index} has shape {tuple(image.shape)} and dtype {image.dtype}; "
            "expected uint8 [H, W, 3] RGB (convert it first, e.g. cv2.cvtColor(img, cv2.COLOR_BGR2RGB))"
        )
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"image {index} is empty ({image.shape[0]}x{image.shape[1]} px)")
    return image


def preprocess(images: Sequence[np.ndarray], load_size: int | None) -> torch.Tensor:
    """uint8 ``[H, W, 3]`` RGB images of one size -> float32 ``[B, 3, H', W']`` normalised."""
    out = []
    for img in images:
        h, w = img.shape[:2]
        size = resized_size(h, w, load_size)
        if size != (h, w):
            img = np.asarray(PILImage.fromarray(img).resize((size[1], size[0]), PILImage.LANCZOS))
        if not img.flags.writeable or not img.flags.c_contiguous:
            img = np.array(img)  # PIL's buffer is read-only
        out.append(torch.from_numpy(img).permute(2, 0, 1))
    x = torch.stack(out).float().div(255)
    mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32)[:, None, None]
    std = torch.tensor(IMAGENET_STD, dtype=torch.float32)[:, None, None]
    return x.sub_(mean).div_(std)


def cell_centres(
    grid: tuple[int, int], stride: int, patch: int, resized: tuple[int, int], source: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel ``(u [w], v [h])`` in the source image of each patch-grid column and row.

    Patch ``ix`` covers resized columns ``stride*ix .. stride*ix + patch - 1``; its centre is the
    reference's ``stride*ix + patch/2`` in edge coordinates, scaled per axis by source/resized and
    shifted by -0.5 into tkc's convention (pixel centres at integers).
    """
    (gh, gw), (rh, rw), (sh, sw) = grid, resized, source
    u = (torch.arange(gw, dtype=torch.float64) * stride + patch / 2) * (sw / rw) - 0.5
    v = (torch.arange(gh, dtype=torch.float64) * stride + patch / 2) * (sh / rh) - 0.5
    return u.float(), v.float()
