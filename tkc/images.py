"""Image batches for descriptor models."""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from tkc.errors import InputError
from tkc.types import Image


def images_to_tensor(images: Sequence[Image]) -> torch.Tensor:
    """uint8 RGB ``[H, W, 3]`` images -> float ``[B, 3, H, W]`` in [0, 1]; checks one size, RGB."""
    if len(images) == 0:
        raise InputError("no images to describe")
    shapes = {np.asarray(im).shape for im in images}
    if len(shapes) != 1:
        raise InputError(f"images of different sizes in one batch: {sorted(shapes)}; resize them to one size")
    shape = next(iter(shapes))
    if len(shape) != 3 or shape[2] != 3:
        raise InputError(f"expected RGB images of shape [H, W, 3], got {shape}")
    arr = np.stack([np.asarray(im) for im in images])
    return torch.from_numpy(arr).permute(0, 3, 1, 2).float() / 255.0
