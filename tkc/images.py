"""Image batches for descriptor models."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from tkc.errors import InputError
from tkc.types import Image


#: the largest image tkc takes, pixels a side: a tactile image is a few hundred pixels and a raw camera
#: frame a few thousand; beyond this an image is not a sensor's, and describing it exhausts memory
MAX_SIDE_PX = 4096


def check_image_size(shape: Sequence[int], where: str) -> None:
    """Refuse an image ``[H, W, ...]`` larger than :data:`MAX_SIDE_PX` on a side (``where`` names it).

    Raises:
        InputError: one sentence with the image's size and the limit.
    """
    h, w = int(shape[0]), int(shape[1])
    if h > MAX_SIDE_PX or w > MAX_SIDE_PX:
        raise InputError(f"{where} is {w}x{h} px, larger than the {MAX_SIDE_PX} px a side tkc takes (a tactile image is "
                         f"a few hundred pixels, e.g. a GelSight Mini's 320x240); give the sensor's image, or crop and "
                         f"resize it to the sensor's size first")


def load_npy(path: str | Path, what: str) -> np.ndarray:
    """A numeric array from a ``.npy`` file (never pickled objects); ``what`` names it in the sentence.

    Raises:
        InputError: not a ``.npy`` file (text, another format), unreadable, or not numbers.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            magic = f.read(6)
    except OSError as e:
        raise InputError(f"{what} {str(p)!r} cannot be read ({e.strerror or type(e).__name__}); check the path") from None
    if magic != b"\x93NUMPY":
        raise InputError(f"{what} {str(p)!r} is not a NumPy .npy file (it lacks the .npy header: a text file or another "
                         f"format); write the array with numpy.save, or give a PNG")
    try:
        arr = np.load(p, mmap_mode="r", allow_pickle=False)  # the header first: the size is checked before reading
        if arr.ndim >= 2:
            check_image_size(arr.shape, f"{what} {str(p)!r}")
        arr = np.array(arr)
    except (ValueError, OSError, EOFError) as e:
        why = ("it holds Python objects, which tkc never loads" if "pickle" in str(e) or "Python objects" in str(e)
               else "it is truncated or damaged")
        raise InputError(f"{what} {str(p)!r} is not a readable numeric .npy array ({why}); write a numeric array with "
                         f"numpy.save") from None
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{what} {str(p)!r} holds {arr.dtype} values, not numbers; write a numeric array with numpy.save")
    return arr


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
