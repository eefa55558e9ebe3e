"""``shape``: the reconstructed gel surface as the registration field.

The contact field (descriptor ``contact``) is the band-passed colour change: for a smooth part
(Gaussian bumps, a cast surface) it changes with the press depth, and the correct pose correlates
no better than chance. The gel's *slopes* inside the contact are the part's own slopes whatever
the depth (the gel takes the part's shape; a deeper press only widens the contact), so this
descriptor registers the surface reconstructed by :mod:`tkc.shape` (the calibration's colour ->
slope model) instead:

* ``field="slopes"`` (default): the in-plane slopes ``(gx, gy)`` (mm per mm: the normals'
  in-plane components up to sign and a factor ``1/sqrt(1 + |g|^2)``), band-passed (a blur of
  ``sigma_px`` minus one of ``highpass_px``), contrast normalised like the contact
  (:func:`tkc.alignment.normalise`, with a floor of ``slope_floor`` so flat gel stays zero);
* ``field="curvature"``: the divergence of the slopes (the height's Laplacian; one channel,
  unchanged by an in-plane rotation), band-passed and normalised the same way;
* ``field="slopes_curvature"``: both; ``field="height"``: the band-passed height (for comparison);
* ``contact_weight`` (0.3): the contact field (:func:`tkc.field.contact_field`) as one more
  channel with this share of the slopes' energy: it lowers the smooth slope field's chance level
  and keeps textured parts (a key's cuts) as determined as under ``contact``.

Keypoints are described by dense RootSIFT as for ``contact`` (the same options).

The calibration: ``calibration=PATH`` (a ``tkc shape calibrate`` file); left unset in the
simulator, the simulated gel is calibrated from simulated ball presses once per process (the sim
sensor offers it, :data:`tkc.shape.SHARED_CALIBRATION`); unset on a real sensor is one sentence
saying what to run.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import cv2
import numpy as np

from tkc import alignment as al
from tkc.errors import ConfigError
from tkc.settings import Range, checked
from tkc.types import Image
from tkc_classic.contact import ContactDescriptor

#: without a no-contact frame, the background is the image blurred by this (px).
SELF_BACKGROUND_PX = 24.0


class ShapeDescriptor(ContactDescriptor):
    """Dense RootSIFT for keypoints; :meth:`field` is the reconstructed surface's slopes (module doc).

    Args:
        calibration: a gel calibration file (``tkc shape calibrate``); None: the sensor's own (the
            simulator calibrates its gel from simulated ball presses), else an error saying what to run.
        field: ``slopes`` (2 channels), ``curvature`` (1), ``slopes_curvature`` (3), ``height`` (1),
            ``slopes_height`` (3); plus one channel of contact field if ``contact_weight > 0``.
        sigma_px: low-pass of the band-pass (px).
        highpass_px: the band-pass removes the blur of this (px): the press's overall tilt and
            the contact's slow outline; wider than the contact descriptor's 12 px, as smooth parts
            have bumps 1-3 mm (16-47 px) wide.
        window_px: contrast normalisation window (px).
        slope_floor: the normalisation's floor (mm/mm): below it the gain grows with the slope
            (strong flanks outweigh the per-grasp pattern's weak false slopes), above it saturates.
        mask_floor: colour change (levels) below which a slope is zero (0: every pixel).
        integrable: replace the slopes by the gradient of their Poisson integral (curl-free).
        contact_weight: share of the contact field's channel in the field's energy (0: none).
        vectors: the slopes are registered as vectors (:class:`tkc.alignment.VectorField`: a
            warp's rotation turns them too); false: as two scalar images (for comparison).
        bin_size, stride, blur_sigma, channels, pooling: the keypoints' dense RootSIFT
            (:class:`~tkc_classic.sift.DenseSift`).
    """

    @checked("descriptor")
    def __init__(self, context: Any = None, calibration: str | None = None,
                 field: Literal["slopes", "curvature", "slopes_curvature", "height", "slopes_height"] = "slopes",
                 sigma_px: Annotated[float, Range(ge=0)] = 2.0, highpass_px: Annotated[float, Range(gt=0)] = 24.0,
                 window_px: Annotated[float, Range(ge=0)] = 16.0, slope_floor: Annotated[float, Range(gt=0)] = 0.3,
                 mask_floor: Annotated[float, Range(ge=0)] = 0.0, integrable: bool = True,
                 contact_weight: Annotated[float, Range(ge=0)] = 0.3, vectors: bool = True,
                 bin_size: Annotated[int, Range(ge=1, le=32)] = 6, stride: Annotated[int, Range(ge=1, le=64)] = 4,
                 blur_sigma: Annotated[float, Range(ge=0)] = 1.0, channels: Literal["gray", "rgb"] = "rgb",
                 pooling: Literal["opencv", "kornia"] = "opencv") -> None:
        super().__init__(context=context, smooth="contact", bin_size=bin_size, stride=stride, blur_sigma=blur_sigma,
                         channels=channels, pooling=pooling)
        self.calibration_file, self.kind = calibration, field
        self.sigma_px, self.highpass_px, self.window_px = float(sigma_px), float(highpass_px), float(window_px)
        self.slope_floor, self.mask_floor, self.integrable = float(slope_floor), float(mask_floor), bool(integrable)
        self.contact_weight, self.vectors = float(contact_weight), bool(vectors)
        self._calibration = None

    def field_for(self, goal: Image, background: Image | None) -> tuple[Any, dict[str, Any]]:
        """Always the shape field (:meth:`field`), whatever the goal's texture."""
        return self.field, {"field": str(getattr(self, "name", "") or "shape"), "kept": 1.0}

    # ----- calibration -----
    def calibration(self):
        """The gel calibration (loaded or built on first use)."""
        if self._calibration is None:
            if self.calibration_file:
                from tkc.shape import Calibration  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

                self._calibration = Calibration.load(self.calibration_file)
            else:
                from tkc.shape import SHARED_CALIBRATION  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

                shared = getattr(self.context, "shared", None) or {}
                provider = shared.get(SHARED_CALIBRATION)
                if provider is None:
                    raise ConfigError(
                        "descriptor=shape needs a gel calibration on this sensor: record ball presses and run "
                        "'tkc shape calibrate --ball-mm D --mm-per-px S --background BG.png PRESS.png ... --out gel.json', "
                        "then pass descriptor.calibration=gel.json (docs/shape.md)")
                self._calibration = provider()
        return self._calibration

    # ----- the field -----
    def slopes(self, image: Image, background: Image | None) -> tuple[np.ndarray, np.ndarray]:
        """``(gx, gy)`` ``[H, W]`` float32 (mm/mm) where the colour changes, 0 elsewhere. Without a
        no-contact frame the image's own wide blur stands for it."""
        calib = self.calibration()
        calib.check_frame(image, "the image")
        img = image.astype(np.float32)
        if background is None:
            bg = al.smooth(img, SELF_BACKGROUND_PX).reshape(img.shape)
        else:
            calib.check_background(background)
            bg = background.astype(np.float32)
        diff = img - bg
        mag = cv2.GaussianBlur(np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)), (0, 0), 1.5)
        h, w = image.shape[:2]
        if self.mask_floor > 0:
            mask = cv2.dilate((mag > self.mask_floor).astype(np.uint8),
                              cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))) > 0
            idx = np.flatnonzero(mask)
        else:
            idx = np.arange(h * w)
        g = np.zeros((h * w, 2), np.float32)
        if len(idx):
            g[idx] = calib.model.predict_frame(diff.reshape(-1, 3)[idx], idx, h, w)
        g = g.reshape(h, w, 2)
        gx, gy = g[..., 0], g[..., 1]
        if self.integrable:  # the nearest gradient field (Poisson): drops the curl of the noise
            from tkc.shape.poisson import integrate  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

            hgt = integrate(gx.astype(np.float64), gy.astype(np.float64))
            gy2, gx2 = np.gradient(hgt)
            gx, gy = gx2.astype(np.float32), gy2.astype(np.float32)
        return gx, gy

    def _band(self, x: np.ndarray) -> np.ndarray:
        return al.band_pass(x, self.sigma_px, self.highpass_px).astype(np.float32)

    def field(self, image: Image, background: Image | None) -> np.ndarray:
        """The registration field ``[H, W, C]`` float32 of a raw sensor image (module doc)."""
        gx, gy = self.slopes(image, background)
        parts = []
        if self.kind in ("slopes", "slopes_height", "slopes_curvature"):
            parts.append(al.normalise(self._band(np.stack([gx, gy], -1)), self.window_px, floor=self.slope_floor)
                         if self.window_px > 0 else self._band(np.stack([gx, gy], -1)) / self.slope_floor)
        if self.kind in ("curvature", "slopes_curvature"):
            # divergence of the slopes per px (the height's Laplacian, scaled): one rotation-invariant channel
            sm = [cv2.GaussianBlur(c, (0, 0), max(self.sigma_px, 1.0)) for c in (gx, gy)]
            div = cv2.Sobel(sm[0], cv2.CV_32F, 1, 0, ksize=3) / 8 + cv2.Sobel(sm[1], cv2.CV_32F, 0, 1, ksize=3) / 8
            floor = self.slope_floor / max(self.highpass_px / 4, 1.0)
            c = al.normalise(self._band(div[..., None]), self.window_px, floor=floor)
            if self.kind == "slopes_curvature":  # the same energy as the slopes' so neither dominates
                c = c * math.sqrt(float((parts[0] ** 2).sum()) / max(float((c ** 2).sum()), 1e-20) / 2)
            parts.append(c)
        if self.kind in ("height", "slopes_height"):
            from tkc.shape.poisson import integrate  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

            su, sv = self.calibration().mm_per_px
            hgt = integrate(gx.astype(np.float64) * su, gy.astype(np.float64) * sv).astype(np.float32)
            parts.append(al.normalise(self._band(hgt[..., None]), self.window_px, floor=0.003))
        if self.contact_weight > 0:  # the contact field beside the shape, with this share of the energy
            c = super().field(image, background)
            e = float((parts[0] ** 2).sum()) / max(float((c ** 2).sum()), 1e-20)
            parts.append(c * math.sqrt(e * self.contact_weight))
        out = np.ascontiguousarray(np.concatenate(parts, -1), dtype=np.float32)
        if self.vectors and self.kind in ("slopes", "slopes_height", "slopes_curvature"):
            return al.VectorField(out, ((0, 1),))  # (gx, gy): the registration turns them with the warp
        return out
