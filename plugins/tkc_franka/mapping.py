"""The sensor plane inside the end-effector frame: Pose2D (mm, deg) <-> 4x4 EE-relative motion (m).

The gripper-plane axes ``x_mm`` and ``z_mm`` are two orthogonal unit vectors ``a`` and ``b`` of
the end-effector (EE) frame; a plane rotation ``theta_deg`` turns ``a`` towards ``b``, i.e. it is
a rotation about ``n = a x b`` (or about the configured ``rotation_axis``, which must be
parallel to ``n``). The rotation centre is the EE origin (the TCP), which lies on the axis
through the sensor calibration's ``center_px``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from tkc.errors import ConfigError
from tkc.types import Pose2D

_NAMED = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def parse_axis(value: Any, what: str) -> np.ndarray:
    """``"+y"``, ``"-z"``, ``"x"`` or a 3-vector -> unit 3-vector."""
    if isinstance(value, str):
        s = value.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        key = s.lstrip("+-")
        if key not in _NAMED:
            raise ConfigError(f"{what} must be one of +x, -x, +y, -y, +z, -z or a 3-vector, got {value!r}")
        return sign * np.asarray(_NAMED[key])
    try:
        v = np.asarray([float(c) for c in value], dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be one of +x, -x, +y, -y, +z, -z or a 3-vector, got {value!r}") from None
    if v.shape != (3,) or np.linalg.norm(v) < 1e-9:
        raise ConfigError(f"{what} must be a non-zero 3-vector, got {value!r}")
    return v / np.linalg.norm(v)


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """3x3 rotation about a unit ``axis`` by ``angle_rad`` (right hand)."""
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1 - math.cos(angle_rad)) * (k @ k)


@dataclass(frozen=True)
class PlaneMapping:
    """Where the gripper plane lies in the EE frame.

    Attributes:
        a: unit EE vector of the plane's +x_mm.
        b: unit EE vector of the plane's +z_mm.
        n: unit rotation axis (EE frame), ``a x b`` unless configured (then +-(a x b)).
    """

    a: np.ndarray
    b: np.ndarray
    n: np.ndarray

    @staticmethod
    def from_config(x_axis: Any = "+y", z_axis: Any = "+z", rotation_axis: Any = None) -> "PlaneMapping":
        a = parse_axis(x_axis, "robot x_axis")
        b = parse_axis(z_axis, "robot z_axis")
        if abs(float(a @ b)) > 1e-6:
            raise ConfigError(f"robot x_axis {x_axis!r} and z_axis {z_axis!r} must be orthogonal EE axes")
        n = np.cross(a, b)
        if rotation_axis is not None:
            r = parse_axis(rotation_axis, "robot rotation_axis")
            if abs(abs(float(r @ n)) - 1.0) > 1e-6:
                raise ConfigError(
                    f"robot rotation_axis {rotation_axis!r} must be perpendicular to x_axis and z_axis "
                    f"(the sensor normal, {np.round(n, 3).tolist()} or its negative)"
                )
            n = r
        return PlaneMapping(a, b, n)

    @property
    def sign(self) -> float:
        """+1 when a plane rotation turns ``a`` towards ``b`` about ``n``, -1 if ``n`` is reversed."""
        return float(np.sign(np.cross(self.a, self.b) @ self.n))

    def to_ee(self, pose: Pose2D) -> np.ndarray:
        """4x4 EE-relative motion (metres) for a plane motion ``pose`` (mm, deg)."""
        m = np.eye(4)
        m[:3, :3] = rotation_about(self.n, self.sign * math.radians(pose.theta_deg))
        m[:3, 3] = (pose.x_mm * self.a + pose.z_mm * self.b) / 1000.0
        return m

    def from_ee(self, rel: np.ndarray) -> Pose2D:
        """Project a 4x4 EE-relative transform (metres) onto the plane (mm, deg)."""
        t = rel[:3, 3] * 1000.0
        ra = rel[:3, :3] @ self.a
        theta = math.degrees(math.atan2(float(ra @ self.b), float(ra @ self.a)))
        return Pose2D(float(t @ self.a), float(t @ self.b), theta)


def rotation_angle_deg(r: np.ndarray) -> float:
    """Angle of a 3x3 rotation, degrees in [0, 180]."""
    c = (float(np.trace(r)) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def as_box(lo: Sequence[float] | None, hi: Sequence[float] | None) -> tuple[np.ndarray, np.ndarray] | None:
    """Validated workspace box (metres, base frame) or None when not configured."""
    if lo is None and hi is None:
        return None
    if lo is None or hi is None:
        raise ConfigError("robot workspace needs both workspace_min_m and workspace_max_m (or neither)")
    try:
        lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"robot workspace bounds must be [x, y, z] in metres, got {lo!r} and {hi!r}") from None
    if lo_a.shape != (3,) or hi_a.shape != (3,) or np.any(lo_a >= hi_a):
        raise ConfigError(f"robot workspace_min_m {lo!r} must be below workspace_max_m {hi!r} on every axis")
    return lo_a, hi_a
