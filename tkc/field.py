"""The dense field the registration stages align (global search, refinement, verification).

A field is ``[H, W, C]`` float32 on the sensor's full pixel grid, locally zero-mean, close to zero
where the gel is not touched. Two kinds:

* the **contact field** (:func:`contact_field`): the band-passed, contrast-normalised contact
  magnitude of image minus no-contact frame, one channel (descriptor ``contact``);
* a **descriptor field** (:class:`DescriptorField`): any descriptor plugin's dense output,
  projected once per demonstration onto the goal's ``components`` principal directions (on the
  goal's contact), resized to full resolution and weighted by where each image is touched. So
  ``descriptor=X`` decides what the registration sees.

A descriptor plugin may define ``field(image, background) -> [H, W, C]`` itself; the pipeline
then uses it as it is (:func:`field_of`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from tkc import alignment as al
from tkc.types import Image

#: what the registration calls: (image, no-contact frame or None) -> [H, W, C] float32
FieldFn = Callable[[Image, "Image | None"], np.ndarray]

COMPONENTS = 6  #: principal directions a descriptor field keeps


def contact_field(image: Image, background: Image | None) -> np.ndarray:
    """The contact field ``[H, W, 1]``: :func:`tkc.alignment.normalise` of
    :func:`tkc.alignment.contact_magnitude` (unsigned, so alike wherever an edge lies)."""
    return al.normalise(al.contact_magnitude(image, background))


def contact_weight(image: Image, background: Image | None, window_px: float = 8.0) -> np.ndarray:
    """Where an image is touched: ``[H, W]`` float32 in [0, 1] (the soft gain of
    :func:`tkc.alignment.normalise`, relative: ~1 on structure, -> 0 on flat gel)."""
    m = al.contact_magnitude(image, background)[..., 0]
    e = cv2.GaussianBlur(m * m, (0, 0), window_px)
    floor = (3.0 * float(np.median(np.abs(m))) + 1e-6) ** 2
    return (e / (e + floor)).astype(np.float32)


@dataclass
class DescriptorField:
    """A descriptor's dense output as a registration field (fit on the goal, see module doc).

    Attributes:
        describe: ``(image, background) -> DenseDescriptors``: the plugin's descriptors of the
            image the pipeline gives it (:meth:`tkc.pipeline.Pipeline.describe_image`, which also
            serves the keypoint matching: one description per image).
        mean: ``[C]`` goal mean descriptor on the contact; basis: ``[k, C]`` principal directions.
        kept: fraction of the goal's descriptor variance (on the contact) the basis keeps.
    """

    describe: Callable[[Image, "Image | None"], object]
    mean: np.ndarray
    basis: np.ndarray
    kept: float

    @staticmethod
    def fit(describe: Callable[[Image, "Image | None"], object], goal: Image, background: Image | None,
            components: int = COMPONENTS) -> "DescriptorField":
        """Principal directions of the goal's descriptors weighted by its contact."""
        d = describe(goal, None)
        x, (h, w) = _cells(d), _grid(d)
        wgt = cv2.resize(contact_weight(goal, background), (w, h), interpolation=cv2.INTER_AREA).reshape(-1)
        wgt = wgt / max(float(wgt.sum()), 1e-12)
        mean = (x * wgt[:, None]).sum(0)
        xc = (x - mean) * np.sqrt(wgt)[:, None]
        _, sv, vt = np.linalg.svd(xc, full_matrices=False)
        k = int(min(components, vt.shape[0]))
        var = sv ** 2
        kept = float(var[:k].sum() / max(float(var.sum()), 1e-20))
        return DescriptorField(describe, mean.astype(np.float32), vt[:k].astype(np.float32), kept)

    def __call__(self, image: Image, background: Image | None) -> np.ndarray:
        d = self.describe(image, background)
        h, w = _grid(d)
        proj = ((_cells(d) - self.mean) @ self.basis.T).reshape(h, w, -1)
        big = cv2.resize(proj, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)
        big = big.reshape(image.shape[0], image.shape[1], -1)
        f = big * contact_weight(image, background)[..., None]
        f = f - al.smooth(f, 12.0).reshape(f.shape)  # locally zero-mean, as the contact field
        return np.ascontiguousarray(f, dtype=np.float32)


def _cells(d) -> np.ndarray:
    """``[h*w, C]`` float32 descriptors of a DenseDescriptors."""
    c, h, w = d.desc.shape
    return d.desc.reshape(c, h * w).T.float().cpu().numpy()


def _grid(d) -> tuple[int, int]:
    return int(d.desc.shape[1]), int(d.desc.shape[2])


def field_of(descriptor, describe: Callable[[Image, "Image | None"], object], goal: Image,
             background: Image | None) -> tuple[FieldFn, dict]:
    """The registration field of a descriptor plugin for one demonstration, and what it is
    (``{"field": name, "kept": fraction}``, plus ``"channels": C`` for a projection, for records): the
    field its ``field_for(goal, background) -> (field, info)`` picks for this demonstration, the plugin's own ``field``
    if it has one, else its dense descriptors (``describe(image, background)``) projected
    (:class:`DescriptorField`)."""
    choose = getattr(descriptor, "field_for", None)
    if callable(choose):  # the plugin picks its field for this demonstration (contact: the shape field of a smooth goal)
        return choose(goal, background)
    own = getattr(descriptor, "field", None)
    if callable(own):  # its channels are counted where the goal's field is computed (ContactEstimator.channels)
        return own, {"field": getattr(descriptor, "name", "") or type(descriptor).__name__, "kept": 1.0}
    f = DescriptorField.fit(describe, goal, background)
    return f, {"field": f"{getattr(descriptor, 'name', '') or type(descriptor).__name__} (projected)",
               "channels": int(f.basis.shape[0]), "kept": round(f.kept, 3)}
