"""Parametric objects as analytic height fields in the object frame.

The object frame is the gripper frame at the demonstrated grasp: (x_mm, z_mm) in the
gripper plane, the demonstrated rotation centre at the origin. ``height_mm(x, z)`` is the
object's surface relative to its contact face (0 on the face, negative on chamfers,
recesses and off the object: ``OFF`` far away).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import torch

from tkc.errors import ConfigError

OFF = -10.0  # mm: "no object here"


def _chamfer(inside_mm: torch.Tensor, chamfer_mm: float) -> torch.Tensor:
    """Height from the signed distance inside an outline (>0 inside): a 45-degree chamfer."""
    if chamfer_mm <= 0:
        return torch.where(inside_mm >= 0, 0.0, OFF)
    h = torch.clamp(inside_mm - chamfer_mm, max=0.0)
    return torch.where(inside_mm >= 0, h, torch.full_like(h, OFF))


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
        web_h = -self.web_depth_mm + torch.clamp(
            torch.minimum(self.rim_radius_mm - r, r - self.hub_radius_mm) - self.web_depth_mm, max=0.0
        )
        web_h = torch.clamp(web_h, min=-self.web_depth_mm)
        return torch.where(web, torch.minimum(h, web_h), h)


@dataclass
class Block:
    """Rectangular block grasped near its top edge (two corners in view at the demonstration).

    Args:
        width_mm, height_mm: block size in the gripper plane.
        top_mm: z of the top edge in the object frame.
        corner_radius_mm: rounding of the corners.
        chamfer_mm: edge chamfer.
    """

    width_mm: float = 18.0
    height_mm_: float = 30.0
    top_mm: float = 3.5
    corner_radius_mm: float = 0.3
    chamfer_mm: float = 0.25

    def height_mm(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        cz = self.top_mm - self.height_mm_ / 2
        rr = self.corner_radius_mm
        qx = (x).abs() - (self.width_mm / 2 - rr)
        qz = (z - cz).abs() - (self.height_mm_ / 2 - rr)
        outside = torch.hypot(qx.clamp(min=0), qz.clamp(min=0)) + torch.clamp(torch.maximum(qx, qz), max=0.0) - rr
        return _chamfer(-outside, self.chamfer_mm)


OBJECTS = {"gear": Gear, "block": Block}


def build_object(cfg: Mapping[str, Any]) -> Any:
    """Build an object from a task's ``object:`` config node (``kind`` + parameters)."""
    cfg = dict(cfg or {})
    kind = cfg.pop("kind", None)
    if kind not in OBJECTS:
        raise ConfigError(f"unknown simulated object kind {kind!r}; available: {', '.join(sorted(OBJECTS))}")
    if kind == "block" and "height_mm" in cfg:
        cfg["height_mm_"] = cfg.pop("height_mm")
    for k, v in list(cfg.items()):
        if isinstance(v, list):
            cfg[k] = tuple(v)
    try:
        return OBJECTS[kind](**cfg)
    except TypeError as e:
        raise ConfigError(f"simulated object {kind!r}: {e}") from None
