"""``contact``: the band-passed contact magnitude as the registration field.

The registration stages (global search, refinement, verification) align this one-channel field
(:func:`tkc.field.contact_field`: image minus no-contact frame, band-passed, unsigned, contrast
normalised). A one-channel field cannot be matched point by point, so the keypoint proposal of
this descriptor describes its points by dense RootSIFT (:class:`~tkc_classic.sift.DenseSift`,
the same options).
"""
from __future__ import annotations

import numpy as np

from tkc.field import contact_field
from tkc.types import Image
from tkc_classic.sift import DenseSift


class ContactDescriptor(DenseSift):
    """Dense RootSIFT for keypoints; :meth:`field` is the contact field ``[H, W, 1]``."""

    def field(self, image: Image, background: Image | None) -> np.ndarray:
        """The registration field of a raw sensor image against its no-contact frame (None: the image alone)."""
        return contact_field(image, background)
