"""Parametric objects as analytic height fields in the object frame.

The object frame is the gripper frame at the demonstrated grasp: (x_mm, z_mm) in the
gripper plane, the demonstrated rotation centre at the origin. ``height_mm(x, z)`` is the
object's surface relative to its contact face (0 on the face, negative on chamfers,
recesses and off the object: ``OFF`` far away).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Mapping

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from tkc.errors import ConfigError
from tkc.images import load_npy
from tkc.settings import Range, validate_node

OFF = -10.0  # mm: "no object here"


def _chamfer(inside_mm: torch.Tensor, chamfer_mm: float) -> torch.Tensor:
    """Height from the signed distance inside an outline (>0 inside): a 45-degree chamfer."""
    if chamfer_mm <= 0:
        return torch.where(inside_mm >= 0, 0.0, OFF)
    h = torch.clamp(inside_mm - chamfer_mm, max=0.0)
    return torch.where(inside_mm >= 0, h, torch.full_like(h, OFF))


def _on_plate(h: torch.Tensor, x: torch.Tensor, z: torch.Tensor, plate_mm: tuple[float, float]) -> torch.Tensor:
    """``h`` on a plate of ``plate_mm`` (width, height) centred on the origin; no object (``OFF``) outside."""
    inside = torch.minimum(plate_mm[0] / 2 - x.abs(), plate_mm[1] / 2 - z.abs())
    return torch.where(inside >= 0, h, torch.full_like(h, OFF))


@dataclass
class Gear:
    """Spur gear lying in the gripper plane, grasped by its upper part.

    Args:
        teeth: number of teeth.
        module_mm: gear module (pitch diameter / teeth).
        center_mm: gear centre (x, z) in the object frame.
        hole_radius_mm: bore radius.
        rim_radius_mm / hub_radius_mm: the web between them is recessed by ``web_depth_mm``.
        chamfer_mm: edge chamfer.
        tooth_phase_deg: angle of a tooth centre, counter-clockwise from +x.
        thickness_mm: face-to-face thickness along the sensor normal (the simulated gripper
            closes to it).
    """

    teeth: int = 20
    module_mm: float = 1.5
    center_mm: tuple[float, float] = (0.0, -12.0)
    hole_radius_mm: float = 4.0
    rim_radius_mm: float = 10.5
    hub_radius_mm: float = 6.5
    web_depth_mm: float = 0.4
    chamfer_mm: float = 0.25
    tooth_phase_deg: float = 90.0
    thickness_mm: float = 8.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        dx, dz = x - self.center_mm[0], z - self.center_mm[1]
        r = torch.hypot(dx, dz)
        phi = torch.atan2(dz, dx) - math.radians(self.tooth_phase_deg)
        m = self.module_mm
        rp = m * self.teeth / 2
        r_tip, r_root = rp + m, rp - 1.25 * m
        # trapezoidal tooth: flat tip over 30% of the pitch, flanks over 25% each side
        frac = torch.remainder(phi * self.teeth / (2 * math.pi) + 0.5, 1.0) - 0.5  # [-0.5, 0.5)
        a = torch.clamp((0.4 - frac.abs()) / 0.25, 0.0, 1.0)
        outline = r_root + (r_tip - r_root) * a
        h = _chamfer(outline - r, self.chamfer_mm)
        h = torch.minimum(h, _chamfer(r - self.hole_radius_mm, self.chamfer_mm))
        web = (r > self.hub_radius_mm) & (r < self.rim_radius_mm)
        # recessed web with 45-degree walls
        web_h = -torch.clamp(torch.minimum(self.rim_radius_mm - r, r - self.hub_radius_mm), max=self.web_depth_mm)
        return torch.where(web, torch.minimum(h, web_h), h)


@dataclass
class Block:
    """Rectangular block grasped near its top edge (two corners in view at the demonstration).

    Args:
        width_mm, height_mm: block size in the gripper plane.
        top_mm: z of the top edge in the object frame.
        corner_radius_mm: rounding of the corners.
        chamfer_mm: edge chamfer.
        thickness_mm: along the sensor normal (the simulated gripper closes to it).
    """

    width_mm: float = 18.0
    height_mm_: float = 30.0
    top_mm: float = 3.5
    corner_radius_mm: float = 0.3
    chamfer_mm: float = 0.25
    thickness_mm: float = 20.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        cz = self.top_mm - self.height_mm_ / 2
        rr = self.corner_radius_mm
        qx = (x).abs() - (self.width_mm / 2 - rr)
        qz = (z - cz).abs() - (self.height_mm_ / 2 - rr)
        outside = torch.hypot(qx.clamp(min=0), qz.clamp(min=0)) + torch.clamp(torch.maximum(qx, qz), max=0.0) - rr
        return _chamfer(-outside, self.chamfer_mm)


@dataclass
class Key:
    """A flat key's blade with bitting cuts along its top edge, a warding groove and a bow.

    The blade runs along x from the tip (``tip_mm``) to the shoulder (``shoulder_mm``), between
    ``bottom_mm`` and ``top_mm`` in z; V-shaped cuts of ``cut_depths_mm`` (one per position, every
    ``cut_pitch_mm`` from ``first_cut_mm``) notch the top edge; a groove of ``groove_depth_mm``
    (45-degree walls) runs along the blade between ``groove_mm`` (z range); the bow is a disc
    of ``bow_radius_mm`` beyond the shoulder with a hole. Fine features: cuts 0.3-1.2 mm deep, 0.2 mm chamfers.
    """

    tip_mm: float = -16.0
    shoulder_mm: float = 14.0
    top_mm: float = 3.0
    bottom_mm: float = -5.0
    first_cut_mm: float = -11.0
    cut_pitch_mm: float = 3.0
    cut_depths_mm: tuple[float, ...] = (0.6, 1.2, 0.3, 0.9, 1.1, 0.4, 0.8, 0.5)
    cut_half_angle_deg: float = 50.0
    groove_mm: tuple[float, float] = (-2.6, -1.4)
    groove_depth_mm: float = 0.3
    bow_radius_mm: float = 11.0
    bow_hole_radius_mm: float = 2.5
    chamfer_mm: float = 0.2
    thickness_mm: float = 2.5

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        slope = math.tan(math.radians(self.cut_half_angle_deg))
        top = torch.full_like(x, self.top_mm)
        for i, depth in enumerate(self.cut_depths_mm):
            xc = self.first_cut_mm + i * self.cut_pitch_mm
            top = torch.minimum(top, self.top_mm - depth + (x - xc).abs() / slope)
        # tip: the top edge slopes down to the tip over the last 3 mm
        top = torch.minimum(top, self.top_mm - 1.5 + (x - self.tip_mm) * 0.5)
        inside = torch.minimum(torch.minimum(top - z, z - self.bottom_mm),
                               torch.minimum(x - self.tip_mm, self.shoulder_mm + 1.0 - x))
        bx = self.shoulder_mm + self.bow_radius_mm - 1.0
        bz = 0.5 * (self.top_mm + self.bottom_mm)
        rb = torch.hypot(x - bx, z - bz)
        bow = torch.minimum(self.bow_radius_mm - rb, rb - self.bow_hole_radius_mm)
        h = _chamfer(torch.maximum(inside, bow), self.chamfer_mm)
        g0, g1 = self.groove_mm
        in_groove = (z > g0) & (z < g1) & (x < self.shoulder_mm) & (x > self.tip_mm + 1.0)
        groove = -torch.clamp(torch.minimum(z - g0, g1 - z), max=self.groove_depth_mm)  # 45-degree walls
        return torch.where(in_groove, torch.minimum(h, groove), h)


@dataclass
class HeightMap:
    """A user height map, sampled bilinearly.

    Args:
        path: ``.npy`` (float heights in mm) or an image (PNG/TIFF, 8 or 16 bit; black = lowest,
            white = ``relief_mm`` above it).
        mm_per_px: size of one map pixel, mm.
        center_mm: object-frame (x, z) of the map's centre; map rows run towards -z.
        relief_mm: height of white for images (ignored for ``.npy``).
        array: the map itself ``[Hm, Wm]`` mm instead of ``path`` (for code).
        thickness_mm: along the sensor normal (the simulated gripper closes to it).
    The highest point is the contact face (height 0); lower points are recessed; outside the map
    there is no object.
    """

    path: str | None = None
    mm_per_px: Annotated[float, Range(gt=0)] = 0.05
    center_mm: tuple[float, float] = (0.0, 0.0)
    relief_mm: float = 1.0
    array: Any = None
    thickness_mm: float = 10.0

    def __post_init__(self) -> None:
        if self.array is None:
            if not self.path:
                raise ConfigError("a heightmap object needs a path: set task.object.path=PART.npy (heights in mm) "
                                  "or a grey PNG/TIFF (with task.object.relief_mm)")
            p = Path(str(self.path)).expanduser()
            if not p.is_file():
                raise ConfigError(f"height map {str(p)!r} does not exist; give the path of a .npy (mm) or a grey PNG")
            if p.suffix.lower() == ".npy":
                arr = load_npy(p, "height map").astype(np.float64)
            else:
                img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
                if img is None:
                    raise ConfigError(f"height map {str(p)!r} is not a readable image")
                if img.ndim == 3:
                    img = img[..., :3].mean(2)
                full = 65535.0 if img.dtype == np.uint16 else 255.0
                arr = img.astype(np.float64) / full * float(self.relief_mm)
        else:
            arr = np.asarray(self.array, dtype=np.float64)
        if arr.ndim != 2 or min(arr.shape) < 2 or not np.isfinite(arr).all():
            raise ConfigError(f"a height map must be a finite 2-D array of at least 2x2, got shape {arr.shape}")
        arr = arr - arr.max()
        self._map = F.pad(torch.from_numpy(arr).float()[None, None], (1, 1, 1, 1), value=OFF)

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        hm, wm = self._map.shape[-2:]
        cu, cv = (wm - 1) / 2, (hm - 1) / 2
        u = (x - self.center_mm[0]) / self.mm_per_px + cu
        v = -(z - self.center_mm[1]) / self.mm_per_px + cv
        grid = torch.stack([u / (wm - 1) * 2 - 1, v / (hm - 1) * 2 - 1], -1).reshape(1, 1, -1, 2)
        out = F.grid_sample(self._map, grid.float(), mode="bilinear", padding_mode="border", align_corners=True)
        return out.reshape(x.shape)


def text_height_map(text: str, char_height_mm: float, mm_per_px: float, relief_mm: float,
                    plate_mm: tuple[float, float], stroke_mm: float) -> np.ndarray:
    """Raised ``text`` (Hershey simplex) centred on a plate: heights ``[Hm, Wm]`` mm (letters 0, plate -relief)."""
    w, h = int(round(plate_mm[0] / mm_per_px)), int(round(plate_mm[1] / mm_per_px))
    img = np.zeros((h, w), np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    thick = max(1, int(round(stroke_mm / mm_per_px)))
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, thick)
    scale = char_height_mm / mm_per_px / max(th, 1)
    thick = max(1, int(round(stroke_mm / mm_per_px)))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    org = ((w - tw) // 2, (h + th) // 2)
    cv2.putText(img, text, org, font, scale, 255, thick, cv2.LINE_AA)
    return img.astype(np.float64) / 255.0 * relief_mm - relief_mm


@dataclass
class Text:
    """A plate with embossed letters (fine features: strokes ``stroke_mm`` wide, ``relief_mm`` high).

    Args:
        text: the letters; char_height_mm: cap height; stroke_mm: line width;
        plate_mm: plate (width, height), larger than the sensor field; center_mm: plate centre;
        relief_mm: letter height above the plate; chamfer_mm: plate edge chamfer.
    """

    text: str = "TKC 42"
    char_height_mm: float = 5.0
    stroke_mm: float = 0.6
    relief_mm: float = 0.3
    plate_mm: tuple[float, float] = (40.0, 24.0)
    center_mm: tuple[float, float] = (0.0, 0.0)
    chamfer_mm: float = 0.3
    thickness_mm: float = 5.0
    resolution_mm: float = 0.03

    def __post_init__(self) -> None:
        arr = text_height_map(self.text, self.char_height_mm, self.resolution_mm, self.relief_mm,
                              self.plate_mm, self.stroke_mm)
        self._map = HeightMap(array=arr, mm_per_px=self.resolution_mm, center_mm=self.center_mm)

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        hx, hz = self.plate_mm[0] / 2, self.plate_mm[1] / 2
        inside = torch.minimum(hx - (x - self.center_mm[0]).abs(), hz - (z - self.center_mm[1]).abs())
        return torch.minimum(self._map.height_mm(x, z), _chamfer(inside, self.chamfer_mm))


def _rng_points(seed: int, n: int, lo: tuple[float, float], hi: tuple[float, float]) -> np.ndarray:
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, 2))


@dataclass
class Thread:
    """Straight parallel ridges (a thread seen side-on, or a knurled bar): V ridges of
    ``pitch_mm`` along x, over a plate wider than the sensor. Genuinely ambiguous: shifting along
    the ridges changes nothing, and shifting across them by one pitch changes nothing either.

    Args:
        pitch_mm: ridge spacing; depth_mm: ridge height; plate_mm: (width, height) of the ridged face.
    """

    pitch_mm: float = 1.5
    depth_mm: float = 0.4
    plate_mm: tuple[float, float] = (60.0, 40.0)
    angle_deg: float = 0.0
    thickness_mm: float = 8.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        t = math.radians(self.angle_deg)
        across = -x * math.sin(t) + z * math.cos(t)
        frac = torch.remainder(across / self.pitch_mm, 1.0)
        h = -self.depth_mm * (2 * (frac - 0.5).abs())  # V profile: 0 at the crest, -depth in the root
        return _on_plate(h, x, z, self.plate_mm)


@dataclass
class Relief:
    """A smooth low relief: ``bumps`` Gaussian bumps 0.1-0.4 mm high and 1-3 mm wide on a plate
    wider than the sensor (a cast or moulded surface without edges)."""

    bumps: int = 40
    seed: int = 7
    height_range_mm: tuple[float, float] = (0.1, 0.4)
    sigma_range_mm: tuple[float, float] = (1.0, 3.0)
    plate_mm: tuple[float, float] = (40.0, 30.0)
    thickness_mm: float = 6.0

    def height_mm_raw(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        rng = np.random.default_rng(self.seed)
        hx, hz = self.plate_mm[0] / 2, self.plate_mm[1] / 2
        h = torch.zeros_like(x)
        for _ in range(self.bumps):
            cx, cz = rng.uniform(-hx, hx), rng.uniform(-hz, hz)
            a, s = rng.uniform(*self.height_range_mm), rng.uniform(*self.sigma_range_mm)
            h = h + a * torch.exp(-((x - cx) ** 2 + (z - cz) ** 2) / (2 * s * s))
        return h

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        hx, hz = self.plate_mm[0] / 2, self.plate_mm[1] / 2
        h = self.height_mm_raw(x, z)
        if not hasattr(self, "_top"):  # the highest point is the contact face (height 0)
            gx, gz = torch.meshgrid(torch.linspace(-hx, hx, 401), torch.linspace(-hz, hz, 301), indexing="ij")
            self._top = float(self.height_mm_raw(gx, gz).max())
        h = h - self._top
        return _on_plate(h, x, z, self.plate_mm)


@dataclass
class Pads:
    """A board with many small raised rectangular pads (an IC footprint or a PCB): ``count`` pads
    of random size (0.4-1.5 mm) and orientation (0 or 90 deg) at random places, ``height_mm`` high."""

    count: int = 60
    seed: int = 3
    size_range_mm: tuple[float, float] = (0.4, 1.5)
    height_mm_: float = 0.25
    plate_mm: tuple[float, float] = (36.0, 28.0)
    grid: bool = False   # True: a regular array (periodic, genuinely ambiguous)
    pitch_mm: float = 2.0
    thickness_mm: float = 3.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        hx, hz = self.plate_mm[0] / 2, self.plate_mm[1] / 2
        h = torch.full_like(x, -self.height_mm_)
        if self.grid:
            fx = torch.remainder(x / self.pitch_mm, 1.0) - 0.5
            fz = torch.remainder(z / self.pitch_mm, 1.0) - 0.5
            on = (fx.abs() < 0.25) & (fz.abs() < 0.18)
            h = torch.where(on, torch.zeros_like(h), h)
        else:
            rng = np.random.default_rng(self.seed)
            for _ in range(self.count):
                cx, cz = rng.uniform(-hx + 1, hx - 1), rng.uniform(-hz + 1, hz - 1)
                a, b = rng.uniform(*self.size_range_mm, size=2) / 2
                if rng.random() < 0.5:
                    a, b = b, a
                on = ((x - cx).abs() < a) & ((z - cz).abs() < b)
                h = torch.where(on, torch.zeros_like(h), h)
        return _on_plate(h, x, z, self.plate_mm)


@dataclass
class Studs:
    """A brick's top: round studs on a square lattice (LEGO's 8 mm pitch, 4.8 mm studs 1.7 mm
    high) on a plate wider than the sensor. Periodic with a period larger than the grasp error
    but inside the search: genuinely ambiguous one period away, and the sensor's appearance
    differs between the studs' places."""

    pitch_mm: float = 8.0
    diameter_mm: float = 4.8
    height_mm_: float = 1.7
    plate_mm: tuple[float, float] = (48.0, 40.0)
    offset_mm: tuple[float, float] = (4.0, 4.0)  # a stud centre (the lattice is not centred on the grasp)
    thickness_mm: float = 9.6

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        fx = torch.remainder((x - self.offset_mm[0]) / self.pitch_mm + 0.5, 1.0) - 0.5
        fz = torch.remainder((z - self.offset_mm[1]) / self.pitch_mm + 0.5, 1.0) - 0.5
        r = torch.hypot(fx, fz) * self.pitch_mm
        top = torch.clamp(self.diameter_mm / 2 - r - 0.1, max=0.0)  # a 0.1 mm chamfer round the top
        h = torch.where(r <= self.diameter_mm / 2, top, torch.full_like(x, -self.height_mm_))
        return _on_plate(h, x, z, self.plate_mm)


@dataclass
class Coin:
    """A coin-like part: a raised rim of ``rim_mm`` width at ``radius_mm``, a field with irregular
    embossing (``marks`` raised strokes of random length and direction), reeding-free edge."""

    radius_mm: float = 12.0
    rim_mm: float = 1.0
    center_mm: tuple[float, float] = (0.0, -5.0)
    marks: int = 25
    seed: int = 11
    relief_mm: float = 0.25
    thickness_mm: float = 2.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        dx, dz = x - self.center_mm[0], z - self.center_mm[1]
        r = torch.hypot(dx, dz)
        h = torch.full_like(x, -self.relief_mm)
        h = torch.where((r > self.radius_mm - self.rim_mm) & (r <= self.radius_mm), torch.zeros_like(h), h)
        rng = np.random.default_rng(self.seed)
        for _ in range(self.marks):
            rad, ang = self.radius_mm * 0.8 * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
            cx, cz = rad * math.cos(ang), rad * math.sin(ang)
            length, width, phi = rng.uniform(0.8, 3.0), rng.uniform(0.3, 0.7), rng.uniform(0, math.pi)
            ux, uz = math.cos(phi), math.sin(phi)
            along = (dx - cx) * ux + (dz - cz) * uz
            across = -(dx - cx) * uz + (dz - cz) * ux
            on = (along.abs() < length / 2) & (across.abs() < width / 2)
            h = torch.where(on, torch.zeros_like(h), h)
        return torch.where(r <= self.radius_mm, _chamfer(self.radius_mm - r, 0.2) + h, torch.full_like(h, OFF))


@dataclass
class Washer:
    """A flat washer (an annulus): x and z are fixed by the contact, the rotation is not.

    Args:
        inner_mm / outer_mm: hole and outer radius; center_mm: its centre in the object frame;
        chamfer_mm: edge chamfer; thickness_mm: along the sensor normal.
    """

    inner_mm: float = 2.75
    outer_mm: float = 6.5
    center_mm: tuple[float, float] = (0.0, 0.0)
    chamfer_mm: float = 0.2
    thickness_mm: float = 1.6

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        r = torch.hypot(x - self.center_mm[0], z - self.center_mm[1])
        return _chamfer(torch.minimum(self.outer_mm - r, r - self.inner_mm), self.chamfer_mm)


@dataclass
class Bars:
    """Straight raised bars of random widths (0.6-2.5 mm, random gaps) at ``angle_deg`` from the
    z axis, over a plate wider than the sensor: free along the bars, a direction that is not an
    image axis; not periodic.

    Args:
        angle_deg: the bars' direction, counter-clockwise from +z; seed: widths and gaps;
        depth_mm: bar height; plate_mm: the plate (width, height); thickness_mm: along the normal.
    """

    angle_deg: float = 6.0
    seed: int = 5
    depth_mm: float = 0.5
    plate_mm: tuple[float, float] = (44.0, 34.0)
    thickness_mm: float = 4.0

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        t = math.radians(self.angle_deg)
        across = x * math.cos(t) + z * math.sin(t)
        edges = torch.from_numpy(np.cumsum(np.random.default_rng(self.seed).uniform(0.6, 2.5, 60)) - 40.0).float()
        on = (torch.searchsorted(edges, across.contiguous()) % 2) == 1
        h = torch.where(on, torch.zeros_like(x), torch.full_like(x, -self.depth_mm))
        return _on_plate(h, x, z, self.plate_mm)


@dataclass
class HexHead:
    """A flat hexagonal head with raised lettering: at a shallow press only the letters touch, at a
    deep one the whole face (the contact grows with the press depth).

    Args:
        flats_mm: across flats; text / char_height_mm / stroke_mm: the lettering; relief_mm: how far
        the letters stand above the face; chamfer_mm: the head's edge chamfer.
    """

    flats_mm: float = 13.0
    text: str = "M8 10.9"
    char_height_mm: float = 2.2
    stroke_mm: float = 0.35
    relief_mm: float = 0.45
    chamfer_mm: float = 0.3
    thickness_mm: float = 5.3
    resolution_mm: float = 0.03

    def __post_init__(self) -> None:
        side = self.flats_mm * 1.2
        arr = text_height_map(self.text, self.char_height_mm, self.resolution_mm, self.relief_mm, (side, side),
                              self.stroke_mm)
        self._letters = HeightMap(array=arr, mm_per_px=self.resolution_mm)

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        ang = torch.atan2(z, x)
        r = torch.hypot(x, z)
        sector = torch.remainder(ang + math.pi / 6, math.pi / 3) - math.pi / 6
        inside = self.flats_mm / 2 - r * torch.cos(sector)  # distance inside the hexagon's nearest flat
        face = torch.maximum(self._letters.height_mm(x, z), torch.full_like(x, -self.relief_mm))
        return torch.minimum(face, _chamfer(inside, self.chamfer_mm) - 0.0)


OBJECTS = {"gear": Gear, "block": Block, "key": Key, "text": Text, "heightmap": HeightMap,
           "thread": Thread, "relief": Relief, "pads": Pads, "coin": Coin, "studs": Studs,
           "washer": Washer, "bars": Bars, "hexhead": HexHead}


def object_schema(cfg: Mapping[str, Any]) -> tuple[type, dict[str, Any]]:
    """The dataclass of a task's ``object:`` node (by its ``kind``) and the node's parameters as
    that dataclass's fields; :func:`tkc.settings.validate` checks them with the rest of the config
    (the simulator's ``task_nodes``).

    Raises:
        ConfigError: unknown kind.
    """
    cfg = dict(cfg or {})
    kind = cfg.pop("kind", None)
    if kind not in OBJECTS:
        raise ConfigError(f"unknown simulated object kind {kind!r}; available: {', '.join(sorted(OBJECTS))}")
    if kind in ("block", "pads") and "height_mm" in cfg:
        cfg["height_mm_"] = cfg.pop("height_mm")
    return OBJECTS[kind], cfg


def build_object(cfg: Mapping[str, Any]) -> Any:
    """Build an object from a task's ``object:`` config node (``kind`` + parameters).

    Raises:
        ConfigError: unknown kind or parameter.
    """
    schema, params = object_schema(cfg)
    return validate_node(schema, params, "task.object")  # the dataclass is the schema: types, unknown keys
