"""Data types exchanged between tkc's stages.

Conventions (see docs/conventions.md):
  * Images are ``np.ndarray`` uint8 ``[H, W, 3]`` RGB as the sensor adapter delivers them.
  * Pixel coordinates are ``(u, v) = (column, row)`` in that image, float, pixel centres at
    integers.
  * Gripper-plane coordinates are ``(x_mm, z_mm)`` in the gripper frame, angles ``theta_deg``
    counter-clockwise about the sensor normal, with the rotation centre at the origin.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from tkc.records import Kind

Image = np.ndarray  # uint8 [H, W, 3] RGB


@dataclass
class DenseDescriptors:
    """Dense descriptors of one image on a separable pixel grid.

    Attributes:
        desc: ``[C, h, w]`` float tensor; cell ``(iy, ix)`` describes the pixel
            ``(u[ix], v[iy])`` of the source image.
        u: ``[w]`` float tensor, column (pixel u) of each grid column, increasing.
        v: ``[h]`` float tensor, row (pixel v) of each grid row, increasing.
        image_size: ``(H, W)`` of the source image in pixels.
        image: the source image, kept for image-based correspondences and pictures.
    """

    desc: torch.Tensor
    u: torch.Tensor
    v: torch.Tensor
    image_size: tuple[int, int]
    image: Image | None = None

    @property
    def grid_shape(self) -> tuple[int, int]:
        return int(self.desc.shape[1]), int(self.desc.shape[2])

    @property
    def channels(self) -> int:
        """Descriptor length C."""
        return int(self.desc.shape[0])

    def dot(self, queries: torch.Tensor) -> torch.Tensor:
        """Dot products ``[K, h*w]`` (float32) of ``queries`` ``[K, C]`` with every cell.

        Correspondence strategies use this (and :meth:`norms`) rather than ``desc`` so that a
        descriptor model may keep its maps factorised (e.g. tkc_dino's log-binning).
        """
        c, h, w = self.desc.shape
        flat = self.desc.reshape(c, h * w)
        if flat.dtype != torch.float32:
            flat = flat.float()
        return queries.to(device=flat.device, dtype=torch.float32) @ flat

    def norms(self) -> torch.Tensor:
        """``[h*w]`` descriptor lengths (float32, >= 1e-12), computed once and cached (a goal's
        are reused for every current image)."""
        cached = getattr(self, "_norms", None)
        if cached is None:
            c, h, w = self.desc.shape
            flat = self.desc.reshape(c, h * w).float()
            cached = (flat * flat).sum(0).sqrt().clamp_min(1e-12)  # ~5x faster than vector_norm over dim 0 on CPU
            self._norms = cached
        return cached

    def nearest_cell(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid cell nearest to each pixel.

        Args:
            uv: ``[K, 2]`` pixel coordinates (u, v).
        Returns:
            ``(iy, ix)`` int arrays of shape ``[K]``.
        """
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        u = self.u.detach().cpu().double().numpy()
        v = self.v.detach().cpu().double().numpy()
        ix = np.abs(u[None, :] - uv[:, :1]).argmin(axis=1)
        iy = np.abs(v[None, :] - uv[:, 1:2]).argmin(axis=1)
        return iy, ix

    def at(self, uv: np.ndarray) -> torch.Tensor:
        """Descriptors ``[K, C]`` of the cells nearest to pixels ``uv`` ``[K, 2]``."""
        iy, ix = self.nearest_cell(uv)
        return self.desc[:, torch.as_tensor(iy), torch.as_tensor(ix)].T


@dataclass
class Matches:
    """Correspondences for K goal keypoints.

    Attributes:
        goal_uv: ``[K, 2]`` goal keypoints (u, v) in pixels.
        current_uv: ``[K, 2]`` matched locations in the current image, pixels.
        scores: ``[K]`` confidence in [0, 1] (cosine similarity for ``argmax``); higher is better.
        heatmaps: optional ``[K, h, w]`` similarity maps on the current descriptor grid.
        valid: optional ``[K]`` bool; False marks a match the correspondence itself rejects
            (e.g. it fails the mutual check). None means all valid.
    """

    goal_uv: np.ndarray
    current_uv: np.ndarray
    scores: np.ndarray
    heatmaps: np.ndarray | None = None
    valid: np.ndarray | None = None

    @property
    def valid_mask(self) -> np.ndarray:
        return np.ones(len(self.scores), bool) if self.valid is None else np.asarray(self.valid, bool)


@dataclass(frozen=True)
class Pose2D:
    """A rigid transform in the gripper plane: rotate by ``theta_deg`` then translate.

    Maps a point ``p`` (mm) to ``R(theta) p + (x_mm, z_mm)``. Used for the displacement dP
    (the gripper's offset from the demonstrated grasp) and for relative motion commands.
    """

    x_mm: float = 0.0
    z_mm: float = 0.0
    theta_deg: float = 0.0

    @property
    def norm_mm(self) -> float:
        return math.hypot(self.x_mm, self.z_mm)

    def matrix(self) -> np.ndarray:
        """3x3 homogeneous matrix."""
        t = math.radians(self.theta_deg)
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, self.x_mm], [s, c, self.z_mm], [0.0, 0.0, 1.0]])

    @staticmethod
    def from_matrix(m: np.ndarray) -> "Pose2D":
        return Pose2D(float(m[0, 2]), float(m[1, 2]), math.degrees(math.atan2(m[1, 0], m[0, 0])))

    def compose(self, other: "Pose2D") -> "Pose2D":
        """``self * other``: apply ``other`` first, then ``self``."""
        return Pose2D.from_matrix(self.matrix() @ other.matrix())

    def inverse(self) -> "Pose2D":
        return Pose2D.from_matrix(np.linalg.inv(self.matrix()))

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """Transform points ``[N, 2]`` (mm)."""
        m = self.matrix()
        return np.asarray(pts, dtype=np.float64) @ m[:2, :2].T + m[:2, 2]

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class SolverResult:
    """What a displacement solver found.

    Attributes:
        pose: object motion goal -> current in the gripper plane (mm, deg).
        rms: RMS residual of the pairs it used, mm (``inf`` = no fit).
        inliers: ``[N]`` bool over the pairs it was given, or None (all used).
    """

    pose: Pose2D
    rms: float
    inliers: np.ndarray | None = None


ESTIMATE_KINDS = tuple(Kind)  # full, partial, ambiguous, refused (tkc.records.Kind)


@dataclass
class Estimate:
    """Everything one call of the pipeline produces for a current image.

    Attributes:
        matches: the correspondences in pixels.
        transform: object motion in the gripper plane, goal -> current (mm, deg).
        displacement: dP, the gripper's offset from the demonstrated grasp (= transform^-1).
        command: the relative gripper motion that undoes dP (= transform).
        residual_mm: RMS distance of the fitted keypoints, mm (inf when no keypoint fit).
        kind: ``full`` (verified, unambiguous: may converge), ``partial`` (a step that never
            counts as convergence), ``ambiguous`` (the contact does not determine the pose; the
            command holds only the constrained part), ``refused``.
        used: ``[K]`` bool, the pairs the solver was given (valid and above min_score).
        inliers: ``[K]`` bool, the pairs the solver kept.
        contact: the contact stages' verdict (tkc.contact.ContactResult) or None.
        timings_s: seconds per stage.
        theta_free: the contact does not determine the rotation (rotationally symmetric): the
            transform holds no rotation and a convergence is in x and z only.
    """

    matches: Matches
    transform: Pose2D
    displacement: Pose2D
    command: Pose2D
    residual_mm: float
    reason: str = ""
    timings_s: dict[str, float] = field(default_factory=dict)
    used: np.ndarray | None = None
    partial: bool = False
    kind: Kind = Kind.FULL
    inliers: np.ndarray | None = None
    contact: Any = None
    theta_free: bool = False

    @staticmethod
    def of(transform: Pose2D, kind: Kind | str, *, matches: Matches, residual_mm: float, reason: str = "",
           used: np.ndarray | None = None, inliers: np.ndarray | None = None, contact: Any = None,
           timings_s: dict[str, float] | None = None, theta_free: bool = False) -> "Estimate":
        """An estimate of ``kind`` for the object motion ``transform`` (goal -> current)."""
        kind = Kind(kind)
        return Estimate(matches=matches, transform=transform, displacement=transform.inverse(), command=transform,
                        residual_mm=residual_mm, reason=reason,
                        timings_s=dict(timings_s or {}), used=used, partial=kind in (Kind.PARTIAL, Kind.AMBIGUOUS),
                        kind=kind, inliers=inliers, contact=contact, theta_free=theta_free)

    def record(self) -> dict[str, Any]:
        """A JSON-serialisable summary."""
        return {
            "kind": self.kind,
            "goal_uv": _rounded(self.matches.goal_uv, 3),
            "current_uv": _rounded(self.matches.current_uv, 3),
            "scores": _rounded(self.matches.scores, 4),
            "valid": self.matches.valid_mask.tolist(),
            "used": self.used.tolist() if self.used is not None else None,
            "inliers": self.inliers.tolist() if self.inliers is not None else None,
            "partial": self.partial,
            "theta_free": self.theta_free,
            "displacement": self.displacement.as_dict(),
            "command": self.command.as_dict(),
            "residual_mm": round(self.residual_mm, 4) if math.isfinite(self.residual_mm) else None,
            "confident": self.kind != "refused",
            "reason": self.reason,
            "contact": self.contact.record() if self.contact is not None else None,
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
        }


def _rounded(a: Any, decimals: int) -> list[Any]:
    """``a`` rounded to ``decimals`` as a list; a value too large to round (a plugin's 1e305 px) is
    kept as it is, without numpy's overflow RuntimeWarning line."""
    a = np.asarray(a)  # its own dtype: float32 scores stay as before
    with np.errstate(over="ignore", invalid="ignore"):
        r = np.round(a, decimals)
    return np.where(np.isfinite(r) | ~np.isfinite(a), r, a).tolist()


@dataclass
class Shape:
    """A reconstructed gel surface (:mod:`tkc.shape.reconstruction`): ``height_mm`` ``[H, W]``
    float32 mm (0 = the undeformed gel, positive = pressed in), ``normals`` ``[H, W, 3]`` float32
    unit vectors, ``contact`` ``[H, W]`` bool (the real contact), ``mm_per_px`` ``(su, sv)``,
    ``pressed`` ``[H, W]`` bool (the contact and the gel's skirt around it; None: the contact)."""

    height_mm: np.ndarray
    normals: np.ndarray
    contact: np.ndarray
    mm_per_px: tuple[float, float]
    pressed: np.ndarray | None = None

    @property
    def depth_mm(self) -> float:
        """Press depth: the peak height."""
        return float(self.height_mm.max())

    @property
    def contact_area_mm2(self) -> float:
        """The real contact's area (mm^2): :attr:`contact` pixels times the pixel's area."""
        return float(self.contact.sum() * self.mm_per_px[0] * self.mm_per_px[1])
