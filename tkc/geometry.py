"""Pixels <-> gripper-plane millimetres, and 2-D rigid fits.

The sensor calibration says how the image the sensor adapter delivers sits in the gripper:

    [x_mm, z_mm]^T = A @ [(u - cu) * su, (v - cv) * sv]^T

with ``(su, sv)`` = ``mm_per_px`` per axis, ``(cu, cv)`` = ``center_px`` (the pixel on the
gripper's rotation axis) and ``A`` = ``axes``, a 2x2 orthonormal matrix (rotation, or a
reflection when the sensor is mounted mirrored). The GelSight Mini default is 0.0634 mm/px,
centre (159.5, 119.5) and ``axes = [[1, 0], [0, -1]]``: image right is +x, image up is +z.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, Callable, Mapping

import numpy as np

from tkc.errors import ConfigError
from tkc.validation import Check, Range, show_value, validate_node
from tkc.types import Pose2D

_Positive = Annotated[float, Range(gt=0)]
_Size = Annotated[int, Range(ge=1)]


def orthonormal(axes: Any) -> bool:
    """Whether ``axes`` is a 2x2 orthonormal matrix (a rotation or a reflection), to 1e-3."""
    try:
        a = np.asarray(axes, dtype=np.float64)
    except (TypeError, ValueError):  # ragged or not numbers
        return False
    return a.shape == (2, 2) and bool(np.isfinite(a).all() and np.allclose(a @ a.T, np.eye(2), atol=1e-3))


#: the rule of ``axes``, checked in the schema pass with every other calibration value
AXES = Check(orthonormal, "a 2x2 orthonormal matrix (rotation or reflection), e.g. [[1,0],[0,-1]]")
_Axes = Annotated[tuple[tuple[float, float], tuple[float, float]], AXES]


@dataclass(frozen=True)
class SensorCalibration:
    """Where the sensor image lies in the gripper frame.

    Attributes:
        mm_per_px: ``(su, sv)`` millimetres per pixel along u (columns) and v (rows).
        center_px: ``(cu, cv)`` pixel of the gripper's rotation centre.
        axes: 2x2 matrix, image mm axes -> gripper (x, z) axes; orthonormal.
        image_size: ``(H, W)`` of the delivered image in pixels.
    """

    mm_per_px: tuple[_Positive, _Positive] = (0.0634, 0.0634)
    center_px: tuple[float, float] = (159.5, 119.5)
    axes: _Axes = ((1.0, 0.0), (0.0, -1.0))
    image_size: tuple[_Size, _Size] = (240, 320)

    def __post_init__(self) -> None:  # built from Python: the rules the schema pass checks in a config
        if not orthonormal(self.axes):
            raise ConfigError(f"sensor.calibration.axes must be {AXES.allowed}, got {show_value(self.axes)}")
        if min(self.mm_per_px) <= 0:
            raise ConfigError(f"sensor.calibration.mm_per_px must be > 0, got {show_value(self.mm_per_px)}")

    @staticmethod
    def from_config(cfg: Mapping[str, Any] | None, key: str = "sensor.calibration",
                    source: Callable[[str], str | None] | None = None) -> "SensorCalibration":
        """Build from a config/JSON mapping, checked by the calibration's schema (the one formatter:
        ``key`` names it, ``source`` where it came from, e.g. a demo.json); missing keys take the
        GelSight Mini defaults; a scalar ``mm_per_px`` is both axes."""
        return validate_node(SensorCalibration, SensorCalibration.normalised(cfg), key, source=source)

    @staticmethod
    def normalised(cfg: Any) -> Any:
        """A calibration mapping as its fields read it: a scalar ``mm_per_px`` is both axes (anything
        but a mapping is returned as it is, for the schema to refuse)."""
        if cfg is not None and not isinstance(cfg, Mapping):
            return cfg
        cfg = dict(cfg or {})
        m = cfg.get("mm_per_px")
        if isinstance(m, (int, float)) and not isinstance(m, bool):
            cfg["mm_per_px"] = [m, m]
        return cfg

    def as_dict(self) -> dict[str, Any]:
        return {
            "mm_per_px": list(self.mm_per_px),
            "center_px": list(self.center_px),
            "axes": [list(r) for r in self.axes],
            "image_size": list(self.image_size),
        }

    @property
    def axes_matrix(self) -> np.ndarray:
        return np.asarray(self.axes, dtype=np.float64)

    @property
    def handedness(self) -> float:
        """+1 if the image-to-gripper mapping preserves angles' sign, -1 if mirrored."""
        return float(np.sign(np.linalg.det(self.axes_matrix)))

    def px_to_mm(self, uv: np.ndarray) -> np.ndarray:
        """Pixels ``[N, 2]`` (u, v) -> gripper plane ``[N, 2]`` (x_mm, z_mm)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        d = (uv - np.asarray(self.center_px)) * np.asarray(self.mm_per_px)
        return d @ self.axes_matrix.T

    def px_to_mm_matrix(self) -> np.ndarray:
        """The ``3x3`` homogeneous matrix of :meth:`px_to_mm`: ``[x_mm, z_mm, 1] = M @ [u, v, 1]``."""
        a = np.asarray(self.axes, float) @ np.diag(np.asarray(self.mm_per_px, float))
        c = np.asarray(self.center_px, float)
        return np.vstack([np.hstack([a, (-a @ c)[:, None]]), [0.0, 0.0, 1.0]])

    def mm_to_px(self, xz: np.ndarray) -> np.ndarray:
        """Gripper plane ``[N, 2]`` (x_mm, z_mm) -> pixels ``[N, 2]`` (u, v)."""
        xz = np.asarray(xz, dtype=np.float64).reshape(-1, 2)
        d = xz @ self.axes_matrix  # inverse of an orthonormal matrix is its transpose
        return d / np.asarray(self.mm_per_px) + np.asarray(self.center_px)

    @property
    def field_mm(self) -> tuple[float, float]:
        """Imaged area ``(width_mm, height_mm)``."""
        h, w = self.image_size
        return w * self.mm_per_px[0], h * self.mm_per_px[1]


def wrap_deg(deg: np.ndarray | float) -> np.ndarray:
    """Angles (deg, any shape) wrapped to [-180, 180)."""
    return (np.asarray(deg, dtype=np.float64) + 180.0) % 360.0 - 180.0


def fit_rigid(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> tuple[Pose2D, float]:
    """Weighted least-squares 2-D rigid transform (no scale) with a reflection guard.

    Args:
        src: ``[K, 2]`` points (mm), K >= 2.
        dst: ``[K, 2]`` points (mm).
        weights: ``[K]`` non-negative weights, default uniform.
    Returns:
        ``(T, rms_mm)`` with ``dst ~ T.apply(src)``.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    w = np.ones(len(src)) if weights is None else np.clip(np.asarray(weights, dtype=np.float64), 0, None)
    if w.sum() <= 0:
        w = np.ones(len(src))
    w = w / w.sum()
    ms, md = w @ src, w @ dst
    s, d = src - ms, dst - md
    h = (s * w[:, None]).T @ d
    u, _, vt = np.linalg.svd(h)
    dsign = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, dsign]) @ u.T  # proper rotation, never a reflection
    t = md - r @ ms
    pose = Pose2D(float(t[0]), float(t[1]), math.degrees(math.atan2(r[1, 0], r[0, 0])))
    res = dst - pose.apply(src)
    return pose, float(np.sqrt((w * (res**2).sum(1)).sum()))


def fit_two_point(src: np.ndarray, dst: np.ndarray) -> tuple[Pose2D, float]:
    """The paper's estimate from two pairs: angle between the segments, then translation of
    their midpoints. Returns ``(T, rms_mm)`` with ``dst ~ T.apply(src)``."""
    src = np.asarray(src, dtype=np.float64)[:2]
    dst = np.asarray(dst, dtype=np.float64)[:2]
    a = math.atan2(*(src[1] - src[0])[::-1])
    b = math.atan2(*(dst[1] - dst[0])[::-1])
    theta = math.degrees(math.atan2(math.sin(b - a), math.cos(b - a)))
    rot = Pose2D(0.0, 0.0, theta)
    t = dst.mean(0) - rot.apply(src.mean(0, keepdims=True))[0]
    pose = Pose2D(float(t[0]), float(t[1]), theta)
    res = dst - pose.apply(src)
    return pose, float(np.sqrt((res**2).sum(1).mean()))
