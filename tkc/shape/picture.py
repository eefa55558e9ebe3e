"""Pictures of a reconstruction: the frame beside its height map (colour-mapped) and shading."""
from __future__ import annotations

import cv2
import numpy as np

from tkc.shape.reconstruction import Shape


def height_picture(image: np.ndarray, shape: Shape) -> np.ndarray:
    """RGB ``[H, 3W, 3]``: the frame | the height (0 .. peak, turbo colour map, peak in mm written)
    | the normals shaded by a light from the upper left."""
    h = shape.height_mm
    peak = max(float(h.max()), 1e-6)
    u8 = np.clip(h / peak * 255, 0, 255).astype(np.uint8)
    hm = cv2.applyColorMap(u8, cv2.COLORMAP_TURBO)[..., ::-1]
    light = np.array([-0.5, -0.5, 0.7])
    light /= np.linalg.norm(light)
    shade = np.clip((shape.normals @ light) * 255, 0, 255).astype(np.uint8)
    out = np.ascontiguousarray(np.concatenate([image, hm, np.repeat(shade[..., None], 3, -1)], 1))
    cv2.putText(out, f"peak {peak:.3f} mm", (image.shape[1] + 4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                cv2.LINE_AA)
    return out
