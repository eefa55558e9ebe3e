"""Taxim optical model of a GelSight Mini with the real sensor's calibration.

Method (Si & Yuan, "Taxim", RA-L 2022), written here in torch; calibration data from the PyPI
package ``taxim`` 1.4.1 (MIT, see ``data/README.md``):

1. the gel is flat (the Mini's gel map is constant); the object's indentation ``d`` [H, W] mm;
2. gel deformation: a pyramid of Gaussian blurs (sigmas 0.90 .. 0.03 mm) of the gel surface
   ``-d``, the central contact region (``d > contact_scale * max d``) re-imposed after each blur,
   then a final 0.06 mm blur;
3. slopes of the deformed surface -> magnitude ``atan(|grad|)`` and direction
   ``atan2(d/dv, d/du)``, binned 125 x 125;
4. each bin holds a per-channel quadratic polynomial in the pixel position (x^2, y^2, xy, x, y, 1,
   native 640x480 pixel units) giving the colour change;
5. added to a real no-contact frame of the same sensor.

Shadows are not rendered. By default the colour of a flat gel (the zero-magnitude bin of each
direction) is subtracted from the table (``flat_reference``): the raw table adds +12..+28 levels
everywhere, which real frames do not show (real ball presses differ from the background by
< 0.3 levels away from the contact).

Noise (see ``shared/notes/gelsight.md``): per-frame white noise, a per-capture smooth offset
pattern plus a per-channel offset, and a per-capture global gain; optional MJPG round trip.

Contract kept by any renderer of this package: ``Renderer(image_size, mm_per_px, **opts)`` and
``render(indent_mm: [H, W] tensor, rng) -> uint8 [H, W, 3] RGB``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from tkc.errors import ConfigError

DATA = Path(__file__).resolve().parent / "data"
CALIB_FILE = DATA / "gelsight_mini_taxim.npz"
BINS = 125


def _gauss_kernel(sigma_px: float) -> torch.Tensor:
    r = max(1, int(math.ceil(3 * sigma_px)))
    x = torch.arange(-r, r + 1, dtype=torch.float32)
    k = torch.exp(-0.5 * (x / sigma_px) ** 2)
    return k / k.sum()


def _blur_axis_small(x: torch.Tensor, k: torch.Tensor, dim: int) -> torch.Tensor:
    """1-D convolution of ``[..., H, W]`` along ``dim`` (-1 or -2) with a short kernel, reflect
    padding, as shifted adds (several times faster than conv2d on a CPU for <= 25 taps)."""
    r = len(k) // 2
    n = x.shape[dim]
    pad = (r, r, 0, 0) if dim == -1 else (0, 0, r, r)
    xp = F.pad(x.reshape(1, -1, *x.shape[-2:]), pad, mode="reflect").reshape(*x.shape[:-2], *(
        (x.shape[-2], n + 2 * r) if dim == -1 else (n + 2 * r, x.shape[-1])))
    out = xp.narrow(dim, 0, n) * float(k[0])
    for i in range(1, len(k)):
        out = out.add(xp.narrow(dim, i, n), alpha=float(k[i]))
    return out


def blur(img: torch.Tensor, sigma_px: float | tuple[float, float], mode: str = "reflect") -> torch.Tensor:
    """Separable Gaussian blur of ``[..., H, W]``; ``sigma_px`` = ``s`` or ``(s_u, s_v)`` pixels."""
    su, sv = (sigma_px, sigma_px) if isinstance(sigma_px, (int, float)) else sigma_px
    shape = img.shape
    if mode == "reflect" and 0 < su <= 4 and 0 < sv <= 4 and min(shape[-2:]) > 26:
        return _blur_axis_small(_blur_axis_small(img, _gauss_kernel(su), -1), _gauss_kernel(sv), -2)
    x = img.reshape(-1, 1, *shape[-2:])
    if su > 0:
        k = _gauss_kernel(su)
        r = min(len(k) // 2, shape[-1] - 1)
        k = k[len(k) // 2 - r : len(k) // 2 + r + 1]
        x = F.conv2d(F.pad(x, (r, r, 0, 0), mode=mode), (k / k.sum()).view(1, 1, 1, -1))
    if sv > 0:
        k = _gauss_kernel(sv)
        r = min(len(k) // 2, shape[-2] - 1)
        k = k[len(k) // 2 - r : len(k) // 2 + r + 1]
        x = F.conv2d(F.pad(x, (0, 0, r, r), mode=mode), (k / k.sum()).view(1, 1, -1, 1))
    return x.reshape(shape)


@dataclass(frozen=True)
class TaximCalibration:
    """The shipped GelSight Mini calibration (converted by ``tools/sim_taxim_data.py``).

    Attributes:
        poly: ``[3, 125, 125, 6]`` float32, RGB colour polynomial per (magnitude, direction) bin, levels.
        background: ``[240, 320, 3]`` uint8 RGB real no-contact frame.
        native_size: ``(H, W)`` of the frames the polynomials were fitted on (480, 640).
        pyramid_sigma_mm, final_sigma_mm: gel deformation blurs, mm.
        background_sigma_mm, background_mix, background_diff_threshold: Taxim's background clean-up.
        contact_scale: fraction of the press depth above which contact is re-imposed.
    """

    poly: np.ndarray
    background: np.ndarray
    native_size: tuple[int, int]
    pyramid_sigma_mm: tuple[float, ...]
    final_sigma_mm: float
    background_sigma_mm: float
    background_mix: float
    background_diff_threshold: float
    contact_scale: float


@lru_cache(maxsize=4)
def load_calibration(path: str | None = None) -> TaximCalibration:
    """Load a calibration ``.npz`` (default: the shipped GelSight Mini one)."""
    p = Path(path) if path else CALIB_FILE
    if not p.is_file():
        raise ConfigError(f"sim optics calibration {str(p)!r} does not exist; leave 'calibration_file' unset for the shipped GelSight Mini one")
    try:
        d = np.load(p)
        return TaximCalibration(
            poly=d["poly"].astype(np.float32),
            background=d["background"],
            native_size=tuple(int(v) for v in d["native_size"]),
            pyramid_sigma_mm=tuple(float(v) for v in d["pyramid_sigma_mm"]),
            final_sigma_mm=float(d["final_sigma_mm"]),
            background_sigma_mm=float(d["background_sigma_mm"]),
            background_mix=float(d["background_mix"]),
            background_diff_threshold=float(d["background_diff_threshold"]),
            contact_scale=float(d["contact_scale"]),
        )
    except (KeyError, ValueError, OSError) as e:
        raise ConfigError(f"sim optics calibration {str(p)!r} is not a Taxim calibration file written by tools/sim_taxim_data.py ({e})") from None


def _synthetic_background(h: int, w: int) -> np.ndarray:
    """Mauve centre (130, 111, 144) to teal corners (36, 77, 74), as measured on real Minis."""
    yy, xx = np.meshgrid(np.linspace(-1, 1, h), np.linspace(-1, 1, w), indexing="ij")
    rad = np.clip((xx**2 + yy**2) / 2.0, 0, 1)[..., None]
    c, k = np.array([130.0, 111.0, 144.0]), np.array([36.0, 77.0, 74.0])
    return np.clip(c + (k - c) * rad, 0, 255).astype(np.uint8)


def load_background(spec: str, image_size: tuple[int, int], calib: TaximCalibration) -> np.ndarray:
    """The no-contact frame ``[H, W, 3]`` uint8 RGB: ``taxim_mini``, ``synthetic`` or an image path
    (PNG/JPG read as a colour image and converted BGR -> RGB, or ``.npy`` uint8 RGB)."""
    h, w = image_size
    if spec == "synthetic":
        return _synthetic_background(h, w)
    if spec == "taxim_mini":
        img = calib.background
    else:
        p = Path(spec).expanduser()
        if not p.is_file():
            raise ConfigError(f"sim background {spec!r} is neither 'taxim_mini', 'synthetic' nor an existing image file")
        if p.suffix.lower() == ".npy":
            from tkc.images import load_npy

            img = load_npy(p, "sim background")
        else:
            img = cv2.imread(str(p), cv2.IMREAD_COLOR)
            img = None if img is None else img[..., ::-1]
        if img is None or img.ndim != 3 or img.shape[2] != 3:
            raise ConfigError(f"sim background {spec!r} is not a readable RGB image")
    if img.shape[:2] != (h, w):
        img = cv2.resize(np.ascontiguousarray(img), (w, h), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img, dtype=np.uint8)


@lru_cache(maxsize=8)
def _background(spec: str, image_size: tuple[int, int], mm_per_px: tuple[float, float],
                calibration_file: str | None) -> torch.Tensor:
    """The renderer's background ``[H, W, 3]`` float: Taxim's clean-up of the no-contact frame
    (15 % of a blurred copy mixed in, except at dark specks)."""
    c = load_calibration(calibration_file)
    f0 = torch.from_numpy(load_background(spec, image_size, c).astype(np.float32)).permute(2, 0, 1)
    s = c.background_sigma_mm
    fb = blur(f0, (s / mm_per_px[0], s / mm_per_px[1]))
    keep = (fb - f0).mean(0, keepdim=True) >= c.background_diff_threshold
    m = c.background_mix
    return torch.where(keep, f0, m * fb + (1 - m) * f0).permute(1, 2, 0).contiguous()


class Renderer:
    """Taxim renderer at the adapter's resolution with a realistic noise model.

    Args:
        image_size: ``(H, W)`` pixels of the delivered image.
        mm_per_px: ``(su, sv)`` mm per pixel along u and v.
        background: ``taxim_mini`` (the real frame shipped with the calibration), ``synthetic``
            (an analytic vignette) or a path to your own sensor's no-contact frame.
        flat_reference: subtract the zero-slope bins' colour so a flat gel renders as the background.
        deform: approximate the gel's elastic spread (Taxim's blur pyramid); False = raw indentation.
        contact_gain: scale of the colour change (1 = calibrated).
        noise_std: per-frame white noise, levels (real: 0.7-1.1).
        pattern_std: per-capture smooth offset pattern std, levels (real captures differ by 1.6-3).
        offset_std: per-capture global per-channel offset std, levels (real: up to ~4).
        gain_std: per-capture global gain std (fraction).
        mjpg_quality: 1..100 = JPEG round trip at that quality (the camera streams MJPG); 0 = off.
        calibration_file: another ``.npz`` written by ``tools/sim_taxim_data.py``.
    """

    #: recorded with generated datasets; bump when the rendered images change.
    version = "taxim-mini-3"

    def __init__(self, image_size=(240, 320), mm_per_px=(0.0634, 0.0634), background: str = "taxim_mini",
                 flat_reference: bool = True, deform: bool = True, contact_gain: float = 1.0,
                 noise_std: float = 0.9, pattern_std: float = 1.2, offset_std: float = 1.2,
                 gain_std: float = 0.01, mjpg_quality: int = 0, calibration_file: str | None = None) -> None:
        self.h, self.w = int(image_size[0]), int(image_size[1])
        self.su, self.sv = float(mm_per_px[0]), float(mm_per_px[1])
        for name, v in (("noise_std", noise_std), ("pattern_std", pattern_std), ("offset_std", offset_std), ("gain_std", gain_std)):
            if v < 0:
                raise ConfigError(f"sim optics {name} must be >= 0, got {v}")
        if not 0 <= int(mjpg_quality) <= 100:
            raise ConfigError(f"sim optics mjpg_quality must be 0 (off) or 1..100, got {mjpg_quality}")
        self.calib = load_calibration(calibration_file)
        self.deform, self.flat_reference, self.contact_gain = bool(deform), bool(flat_reference), float(contact_gain)
        self.noise_std, self.pattern_std, self.offset_std, self.gain_std = map(float, (noise_std, pattern_std, offset_std, gain_std))
        self.mjpg_quality = int(mjpg_quality)
        c = self.calib
        table = torch.from_numpy(c.poly).permute(1, 2, 0, 3).contiguous()  # [mag, dir, 3, 6]
        self.poly_raw = table.reshape(BINS * BINS, 3, 6)
        if self.flat_reference:  # a zero slope changes nothing, whatever its (meaningless) direction
            table = table - table[:1]
        self.poly = table.reshape(BINS * BINS, 3, 6).contiguous()  # [bins, 3, 6]
        nh, nw = c.native_size
        vv, uu = torch.meshgrid(torch.arange(self.h, dtype=torch.float64) * nh / self.h,
                                torch.arange(self.w, dtype=torch.float64) * nw / self.w, indexing="ij")
        x, y = uu.reshape(-1), vv.reshape(-1)
        self.features = torch.stack([x * x, y * y, x * y, x, y, torch.ones_like(x)], -1).float()  # [HW, 6]
        self.background = _background(background, (self.h, self.w), (self.su, self.sv), calibration_file).clone()
        self._capture: tuple[torch.Tensor, float] | None = None

    # ----- optics -----
    @staticmethod
    def _bin(mag: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
        im = torch.floor(mag / (0.5 * math.pi / (BINS - 1))).long().clamp(0, BINS - 1)
        idr = torch.floor((direction + math.pi) / (2 * math.pi / (BINS - 1))).long().clamp(0, BINS - 1)
        return im * BINS + idr

    def _lookup(self, idx: torch.Tensor, table: torch.Tensor | None = None) -> torch.Tensor:
        """Colour change ``[H, W, 3]`` (levels) for flat bin indices ``[H*W]`` (``table`` default: ``poly``)."""
        if table is None and self.flat_reference:
            # zero-magnitude bins change nothing: evaluate the polynomials only where the gel slopes
            sel = torch.nonzero(idx >= BINS).reshape(-1)
            out = torch.zeros(self.h * self.w, 3)
            if len(sel):
                out[sel] = torch.einsum("nck,nk->nc", self.poly[idx[sel]], self.features[sel])
            return out.reshape(self.h, self.w, 3)
        coef = (self.poly if table is None else table)[idx]  # [HW, 3, 6]
        return torch.einsum("nck,nk->nc", coef, self.features).reshape(self.h, self.w, 3)

    @property
    def margin_px(self) -> int:
        """Pixels of indentation :meth:`gel_surface` wants beyond each image border: the gel's
        spread near a border depends on the object outside the view (without them the deformation
        blurs reflect the view's own contact at the border, which distorts edges near it by an
        amount anchored to the image, not to the object)."""
        if not self.deform:
            return 0
        widest = max((*self.calib.pyramid_sigma_mm, self.calib.final_sigma_mm)) / min(self.su, self.sv)
        return int(math.ceil(2.5 * widest))

    def gel_surface(self, indent_mm: torch.Tensor) -> torch.Tensor:
        """Deformed gel ``[H, W]`` (mm towards the camera, >= 0) for an indentation ``[H + 2m, W + 2m]``
        (mm): the image's pixels plus ``m >= 0`` pixels beyond each border (see :attr:`margin_px`)."""
        m = (indent_mm.shape[0] - self.h) // 2 if indent_mm.ndim == 2 else -1
        if m < 0 or indent_mm.shape != (self.h + 2 * m, self.w + 2 * m):
            raise ConfigError(f"sim optics: indentation of shape {tuple(indent_mm.shape)} for a {self.h}x{self.w} sensor")
        d = indent_mm.float().clamp(min=0.0)
        depth = float(d.max())
        if not self.deform or depth <= 0:
            return d[m:m + self.h, m:m + self.w]
        mask = d > self.calib.contact_scale * depth
        out = d
        for s in self.calib.pyramid_sigma_mm:
            out = torch.where(mask, d, self._smooth(out, s / self.su, s / self.sv))
        s = self.calib.final_sigma_mm
        return blur(out, (s / self.su, s / self.sv))[m:m + self.h, m:m + self.w]

    @staticmethod
    def _smooth(x: torch.Tensor, su: float, sv: float) -> torch.Tensor:
        """Gaussian blur ``[H, W]``; wide ones (> 3 px) at half resolution (4x cheaper, same result
        to < 1 % of the indentation for such smooth fields)."""
        if min(su, sv) <= 3.0 or min(x.shape) < 16:
            return blur(x, (su, sv))
        h, w = x.shape
        small = F.avg_pool2d(x[None, None], 2, ceil_mode=True)
        small = blur(small, (su / 2, sv / 2))
        return F.interpolate(small, size=(h, w), mode="bilinear", align_corners=False)[0, 0]

    def contact_diff(self, indent_mm: torch.Tensor) -> torch.Tensor:
        """Colour change ``[H, W, 3]`` float (levels) caused by the contact (``indent_mm`` as in
        :meth:`gel_surface`)."""
        return self._lookup(self.bins(indent_mm)) * self.contact_gain

    def bins(self, indent_mm: torch.Tensor) -> torch.Tensor:
        """Flat (magnitude, direction) bin index ``[H*W]`` of the deformed gel's slope at each pixel."""
        g = self.gel_surface(indent_mm)
        gv, gu = torch.gradient(g, spacing=(self.sv, self.su))
        return self._bin(torch.atan(torch.hypot(gu, gv)), torch.atan2(gv, gu)).reshape(-1)

    def clean(self, indent_mm: torch.Tensor) -> torch.Tensor:
        """Noise-free image ``[H, W, 3]`` float in levels (0-255, unclipped)."""
        return self.background + self.contact_diff(indent_mm)

    # ----- noise -----
    def new_capture(self, rng: np.random.Generator) -> None:
        """Draw the per-capture state: smooth offset pattern ``[H, W, 3]`` and global gain."""
        gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
        h8, w8 = max(2, self.h // 16), max(2, self.w // 16)
        coarse = torch.randn(1, 3, h8, w8, generator=gen)
        pat = F.interpolate(coarse, size=(self.h, self.w), mode="bicubic", align_corners=False)[0]
        pat = blur(pat, 6.0)
        pat = (pat - pat.mean((1, 2), keepdim=True)) / pat.std(dim=(1, 2), keepdim=True).clamp(min=1e-6)
        pat = pat * self.pattern_std + torch.randn(3, 1, 1, generator=gen) * self.offset_std
        gain = 1.0 + self.gain_std * float(torch.randn(1, generator=gen))
        self._capture = (pat.permute(1, 2, 0).contiguous(), gain)

    def render(self, indent_mm: torch.Tensor, rng: np.random.Generator) -> np.ndarray:
        """uint8 ``[H, W, 3]`` RGB frame for an indentation ``[H, W]`` mm (new capture state if none yet)."""
        if self._capture is None:
            self.new_capture(rng)
        pattern, gain = self._capture
        img = self.clean(indent_mm) * gain + pattern
        if self.noise_std > 0:
            gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
            img = img + torch.randn(img.shape, generator=gen) * self.noise_std
        out = img.clamp(0, 255).round().to(torch.uint8).numpy()
        if self.mjpg_quality:
            ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, self.mjpg_quality])
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
        return np.ascontiguousarray(out)
