"""``contact``: the band-passed contact magnitude as the registration field.

The registration stages (global search, refinement, verification) align this one-channel field
(:func:`tkc.field.contact_field`: image minus no-contact frame, band-passed, unsigned, contrast
normalised). A one-channel field cannot be matched point by point, so the keypoint proposal of
this descriptor describes its points by dense RootSIFT (:class:`~tkc_classic.sift.DenseSift`,
the same options).

A smooth part (Gaussian bumps, a cast surface) barely changes the colour within the contact
field's band, and its contact correlates no better than chance. Once per demonstration
(:meth:`ContactDescriptor.field_for`) the goal's texture is measured -- the 99.5th percentile of
its contact magnitude, in colour levels: 3.4 and 6.9 on the simulator's smooth reliefs, 10.9-12.8
on the held-out smooth waves and flat bar, 19.5 or more on every textured suite object -- and
below ``smooth_below`` the registration aligns the gel's
reconstructed slopes (:class:`~tkc_classic.shape.ShapeDescriptor`, its defaults) instead, when a
gel calibration is available (the simulator's own, or the sensor's ``sensor.calibration_file``).
One rule for every object, opt-in (``smooth=shape``): by default (``smooth=contact``) the contact
field is registered whatever the goal, because over 40 stress seeds the relief's shape field
converged with its rotation 2.05 deg off once (a false convergence; twice, 2.02 deg, before the slopes
were registered as vectors), docs/shape.md.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np

from tkc import alignment as al
from tkc import registry
from tkc.errors import ConfigError
from tkc.field import FieldFn, contact_field
from tkc.settings import Range, checked
from tkc.types import Image
from tkc_classic.sift import DenseSift

#: a goal whose contact magnitude's 99.5th percentile is below this (colour levels) is smooth
SMOOTH_BELOW = 9.0


def texture(goal: Image, background: Image | None) -> float:
    """The goal's texture: the 99.5th percentile of :func:`tkc.alignment.contact_magnitude`'s
    absolute value (colour levels, 0-255 scale)."""
    return float(np.percentile(np.abs(al.contact_magnitude(goal, background)), 99.5))


class ContactDescriptor(DenseSift):
    """Dense RootSIFT for keypoints; :meth:`field` is the contact field ``[H, W, 1]``.

    Args:
        context: the build context (the sensor's gel calibration, for smooth parts).
        smooth: the field of a smooth goal (:meth:`field_for`): ``shape`` (the gel's slopes) or
            ``contact`` (always the contact field: the default, see the module doc).
        smooth_below: a goal whose :func:`texture` is below this (colour levels) is smooth.
        bin_size, stride, blur_sigma, channels, pooling: the keypoints' dense RootSIFT
            (:class:`~tkc_classic.sift.DenseSift`); ``channels`` is ``gray`` here (``sift``'s is
            ``rgb``): the keypoint fit is one starting point of the registration, which ends within
            microns of the same optimum from the grey fit (13 objects x 8 stress images: every kind
            equal, poses within 0.008 mm), and grey RootSIFT costs a quarter (29 -> 7.5 ms a frame).
    """

    @checked("descriptor")
    def __init__(self, context: Any = None, smooth: Literal["shape", "contact"] = "contact",
                 smooth_below: Annotated[float, Range(ge=0)] = SMOOTH_BELOW,
                 bin_size: Annotated[int, Range(ge=1, le=32)] = 6, stride: Annotated[int, Range(ge=1, le=64)] = 4,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.0, channels: Literal["gray", "rgb"] = "gray",
                 pooling: Literal["opencv", "kornia"] = "opencv") -> None:
        super().__init__(bin_size=bin_size, stride=stride, blur_sigma=blur_sigma, channels=channels, pooling=pooling)
        self.context, self.smooth, self.smooth_below = context, smooth, float(smooth_below)

    def field(self, image: Image, background: Image | None) -> np.ndarray:
        """The registration field of a raw sensor image against its no-contact frame (None: the image alone)."""
        return contact_field(image, background)

    def field_for(self, goal: Image, background: Image | None) -> tuple[FieldFn, dict[str, Any]]:
        """The field registered for this demonstration and what it is (for records): the contact
        field, or for a smooth goal (:func:`texture` below ``smooth_below``) with a gel
        calibration available, the shape field (module doc)."""
        name = str(getattr(self, "name", "") or "contact")
        t = texture(goal, background)
        info: dict[str, Any] = {"field": name, "kept": 1.0, "texture": round(t, 2)}
        if self.smooth != "shape" or t >= self.smooth_below:
            return self.field, info
        shape = registry.build("descriptor", {"name": "shape"}, self.context)  # the registered shape field
        try:
            shape.calibration()
        except ConfigError:  # no gel calibration on this sensor: the contact field, and the record says why
            info["smooth"] = "no gel calibration (sensor.calibration_file): the contact field"
            return self.field, info
        info["field"] = "shape (smooth goal)"
        return shape.field, info
