"""Fit the sensor calibration (mm/px per axis, image-to-gripper axes, rotation centre) from
known gripper offsets and the keypoint motion they cause in the image.

Model (see :mod:`tkc.geometry`): a keypoint at pixel ``uv`` lies at ``q = A S (uv - c)`` in the
gripper plane (mm). Moving the gripper by ``O`` (its offset dP from the reference grasp) moves
every object point to ``q' = O^-1 q``. Stages, each linear:

1. translations only: the mean image displacement is ``d = M t`` with ``M = -(A S)^-1``;
   least squares for ``M`` gives ``A S = -M^-1``, hence ``S`` (column norms) and ``A``
   (orthonormalised; snapped to the nearest axis permutation/sign flip when within 15 deg);
2. ``S`` refitted with ``A`` fixed;
3. the rotation centre ``c`` from every keypoint of the rotated grasps:
   ``(R' - I) A S c = R' A S uv - A S uv' + t'`` with ``O^-1 = (R', t')``;
4. residuals: predicted against measured keypoints, per observation (px and mm); matches
   off by more than ``max(3 x median, 2 px)`` are dropped and the fit repeated once.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from tkc.errors import InputError
from tkc.geometry import SensorCalibration
from tkc.types import Pose2D


@dataclass
class Observation:
    """One re-grasp: the gripper's offset from the reference grasp and the keypoint matches.

    Attributes:
        offset: dP of this grasp (mm, deg), from the commanded motion or the robot's kinematics.
        goal_uv: ``[K, 2]`` keypoints in the reference image (px).
        current_uv: ``[K, 2]`` their matches in this grasp's image (px).
    """

    offset: Pose2D
    goal_uv: np.ndarray
    current_uv: np.ndarray
    keep: np.ndarray | None = None  # [K] bool, matches used by the fit


@dataclass
class CalibrationFit:
    calibration: SensorCalibration
    residual_px: list[float] = field(default_factory=list)  # RMS per observation
    residual_mm: list[float] = field(default_factory=list)
    dropped: int = 0
    snapped: bool = False
    raw_axes: np.ndarray | None = None

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residual_px)))) if self.residual_px else float("nan")

    @property
    def rms_mm(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residual_mm)))) if self.residual_mm else float("nan")


def _signed_permutations() -> list[np.ndarray]:
    out = []
    for perm in itertools.permutations(range(2)):
        for signs in itertools.product((1.0, -1.0), repeat=2):
            m = np.zeros((2, 2))
            for r, (c, s) in enumerate(zip(perm, signs)):
                m[r, c] = s
            out.append(m)
    return out


def _orthonormal(a: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(a)
    return u @ vt


def _snap(a: np.ndarray, max_deg: float) -> tuple[np.ndarray, bool]:
    best = min(_signed_permutations(), key=lambda p: float(np.abs(a - p).max()))
    # angle between the fitted and the snapped axes (both orthonormal, same handedness when close)
    if np.sign(np.linalg.det(best)) == np.sign(np.linalg.det(a)):
        r = best.T @ a
        ang = math.degrees(abs(math.atan2(r[1, 0], r[0, 0])))
        if ang <= max_deg:
            return best, True
    return a, False


def _inv(o: Pose2D) -> tuple[np.ndarray, np.ndarray]:
    m = o.inverse().matrix()
    return m[:2, :2], m[:2, 2]


def _fit_once(obs: list[Observation], image_size: tuple[int, int], snap_deg: float | None) -> tuple[SensorCalibration, bool, np.ndarray]:
    trans = [o for o in obs if abs(o.offset.theta_deg) < 1e-6 and o.offset.norm_mm > 1e-6]
    if len(trans) < 2:
        raise InputError("calibration needs at least two pure translations of the gripper (along x and z)")
    t = np.array([[o.offset.x_mm, o.offset.z_mm] for o in trans])
    if abs(np.linalg.det(t.T @ t)) < 1e-9 * max(1.0, float(np.abs(t).max()) ** 4):
        raise InputError("calibration translations are all along one direction; move along both x and z")
    # the median displacement: one wrong match among K >= 3 does not bias the scale
    d = np.array([np.median(o.current_uv[o.keep] - o.goal_uv[o.keep], axis=0) for o in trans])
    m_t, *_ = np.linalg.lstsq(t, d, rcond=None)  # d = t @ M^T
    m = m_t.T
    if abs(np.linalg.det(m)) < 1e-12:
        raise InputError("the image did not move with the gripper; check that the object is grasped and in view")
    n = -np.linalg.inv(m)  # A S
    s0 = np.linalg.norm(n, axis=0)
    raw = _orthonormal(n / s0)
    a, snapped = (_snap(raw, snap_deg) if snap_deg is not None else (raw, False))
    # refit S with A fixed: d_j = -(A^T t)_j / s_j
    at = t @ a  # rows: (A^T t_i)
    inv_s = np.array([-(d[:, j] @ at[:, j]) / max(float(at[:, j] @ at[:, j]), 1e-12) for j in range(2)])
    if np.any(inv_s <= 0):
        raise InputError("the fitted mm/px is not positive; the keypoint matches disagree with the gripper motion")
    s = 1.0 / inv_s
    a_s = a @ np.diag(s)
    rows, rhs = [], []
    for o in obs:
        if abs(o.offset.theta_deg) < 1e-6:
            continue
        r_, t_ = _inv(o.offset)
        for uv, uv2 in zip(o.goal_uv[o.keep], o.current_uv[o.keep]):
            rows.append((r_ - np.eye(2)) @ a_s)
            rhs.append(r_ @ a_s @ uv - a_s @ uv2 + t_)
    h, w = image_size
    if rows:
        c, *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)
    else:
        c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    calib = SensorCalibration(mm_per_px=(float(s[0]), float(s[1])), center_px=(float(c[0]), float(c[1])),
                              axes=tuple(tuple(float(x) for x in row) for row in a), image_size=(int(h), int(w)))
    return calib, snapped, raw


def predict(calib: SensorCalibration, o: Observation) -> np.ndarray:
    """Where the reference keypoints should appear after the gripper offset ``o.offset`` (px)."""
    return calib.mm_to_px(o.offset.inverse().apply(calib.px_to_mm(o.goal_uv)))


def fit_calibration(obs: list[Observation], image_size: tuple[int, int], snap_deg: float | None = 15.0) -> CalibrationFit:
    """Fit the calibration from observations (see the module docstring)."""
    for o in obs:
        o.goal_uv = np.asarray(o.goal_uv, dtype=np.float64)
        o.current_uv = np.asarray(o.current_uv, dtype=np.float64)
        o.keep = np.ones(len(o.goal_uv), bool)
    calib, snapped, raw = _fit_once(obs, image_size, snap_deg)
    errs = [np.linalg.norm(predict(calib, o) - o.current_uv, axis=1) for o in obs]
    limit = max(3.0 * float(np.median(np.concatenate(errs))), 2.0)
    dropped = 0
    for o, e in zip(obs, errs):
        keep = e <= limit
        if keep.sum() >= 1:
            dropped += int((~keep).sum())
            o.keep = keep
    if dropped:
        calib, snapped, raw = _fit_once(obs, image_size, snap_deg)
    fit = CalibrationFit(calib, dropped=dropped, snapped=snapped, raw_axes=raw)
    mean_s = float(np.mean(calib.mm_per_px))
    for o in obs:
        e = np.linalg.norm(predict(calib, o)[o.keep] - o.current_uv[o.keep], axis=1)
        rms = float(np.sqrt(np.mean(e**2)))
        fit.residual_px.append(rms)
        fit.residual_mm.append(rms * mean_s)
    return fit


def calibration_moves(step_mm: float, step_deg: float, repeats: int = 1) -> list[Pose2D]:
    """The offsets visited: +-x, +-z, +-theta (each from the reference grasp), ``repeats`` times."""
    base = [Pose2D(step_mm, 0, 0), Pose2D(-step_mm, 0, 0), Pose2D(0, step_mm, 0), Pose2D(0, -step_mm, 0)]
    if step_deg:
        base += [Pose2D(0, 0, step_deg), Pose2D(0, 0, -step_deg)]
    return base * max(1, int(repeats))
