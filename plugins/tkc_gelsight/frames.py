"""The vendor image pipeline: BGR camera frame -> crop the border -> resize -> RGB."""
from __future__ import annotations

import cv2
import numpy as np

from tkc.errors import ConfigError
from tkc.types import Image

#: the vendor crop: 15 % of each border (older vendor code used 1/7).
VENDOR_CROP = 0.15
#: the delivered image size (H, W), as the vendor SDK and the paper use it.
OUTPUT_SIZE = (240, 320)


def check_crop(crop: float) -> float:
    crop = float(crop)
    if not 0.0 <= crop < 0.5:
        raise ConfigError(f"sensor crop must be a border fraction in [0, 0.5), got {crop}; the vendor value is 0.15")
    return crop


def check_size(size: object) -> tuple[int, int]:
    try:
        h, w = (int(s) for s in size)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ConfigError(f"sensor output_size must be [height, width] in pixels, got {size!r}") from None
    if h < 8 or w < 8:
        raise ConfigError(f"sensor output_size must be at least 8x8 pixels, got {[h, w]}")
    return h, w


def process_frame(bgr: np.ndarray, crop: float = VENDOR_CROP, output_size: tuple[int, int] = OUTPUT_SIZE) -> Image:
    """Vendor crop and resize of one camera frame.

    Args:
        bgr: ``[H, W, 3]`` uint8 BGR frame as OpenCV delivers it (``[H, W]`` grey is accepted).
        crop: fraction of each border to drop (0.15 drops 15 % left, right, top and bottom).
        output_size: ``(height, width)`` of the result in pixels.
    Returns:
        ``[output_size[0], output_size[1], 3]`` uint8 RGB.
    """
    from tkc.images import check_image_size

    check_image_size(bgr.shape, "the sensor's frame")  # a wrong camera mode or file: refused, never resized
    if bgr.ndim == 2:
        bgr = cv2.cvtColor(bgr, cv2.COLOR_GRAY2BGR)
    h, w = bgr.shape[:2]
    dy, dx = int(round(h * crop)), int(round(w * crop))
    roi = bgr[dy : h - dy, dx : w - dx]
    oh, ow = output_size
    interp = cv2.INTER_AREA if roi.shape[0] > oh else cv2.INTER_LINEAR
    if roi.shape[:2] != (oh, ow):
        roi = cv2.resize(roi, (ow, oh), interpolation=interp)
    return cv2.cvtColor(np.ascontiguousarray(roi), cv2.COLOR_BGR2RGB)
