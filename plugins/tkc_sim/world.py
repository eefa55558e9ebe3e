"""The simulated world: an object that stays where it was grasped, and a gripper whose offset
from the demonstrated grasp is the ground truth dP.

Re-grasp physics: each closing of the gripper adds a Gaussian error (x, z, theta) in the gripper
frame, optionally a slip of the object along gravity (-z in the gripper frame, i.e. the offset
grows in +z), and draws this grasp's press depth and finger opening.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch

from tkc.errors import ConfigError, HardwareError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext
from tkc.types import Pose2D
from tkc_sim.objects import build_object

WORLD_KEY = "tkc_sim.world"


@dataclass
class Slip:
    """Slip on closing: with ``probability`` the object slides ``|N(mean_mm, std_mm)|`` down
    (gripper -z) and turns by ``N(0, theta_std_deg)``."""

    probability: float = 0.0
    mean_mm: float = 0.0
    std_mm: float = 0.0
    theta_std_deg: float = 0.0

    @staticmethod
    def from_config(cfg: Mapping[str, Any] | None) -> "Slip":
        cfg = dict(cfg or {})
        bad = set(cfg) - {"probability", "mean_mm", "std_mm", "theta_std_deg"}
        if bad:
            raise ConfigError(f"robot sim slip has unknown key(s) {sorted(bad)}; use probability, mean_mm, std_mm, theta_std_deg")
        s = Slip(**{k: float(v) for k, v in cfg.items()})
        if not 0.0 <= s.probability <= 1.0 or s.std_mm < 0 or s.theta_std_deg < 0:
            raise ConfigError(f"robot sim slip needs 0 <= probability <= 1 and non-negative stds, got {cfg}")
        return s


class SimWorld:
    """Object + gripper state.

    Attributes:
        offset: the gripper's true offset from the demonstrated grasp (object frame).
        grasped: whether the fingers hold the object (the gripper cannot shift while grasped).
        grasp_count: closings so far (the sensor starts a new capture state at each).
        press_depth_mm / width_mm: this grasp's press depth and finger opening.
        last_slip: the slip added at the last closing (Pose2D, gripper frame).
    """

    def __init__(self, obj: Any, calibration: SensorCalibration, rng: np.random.Generator) -> None:
        self.obj = obj
        self.calibration = calibration
        self.rng = rng
        self.offset = Pose2D()
        self.grasped = False
        self.grasp_count = 0
        self.press_depth_mm = 0.5
        self.regrasp_sigma = Pose2D(0.0, 0.0, 0.0)
        self.press_depth_range_mm = (0.5, 0.5)
        self.width_nominal_mm = float(getattr(obj, "thickness_mm", 20.0))
        self.width_std_mm = 0.0
        self.width_mm = self.width_nominal_mm
        self.slip = Slip()
        self.last_slip = Pose2D()
        self._grids: dict[int, torch.Tensor] = {}

    def _pix_mm(self, supersample: int) -> torch.Tensor:
        """Gripper-plane mm ``[H*s, W*s, 2]`` of the sub-pixel centres (s x s per pixel)."""
        if supersample not in self._grids:
            h, w = self.calibration.image_size
            s = supersample
            off = (np.arange(s) + 0.5) / s - 0.5
            vv = (np.arange(h)[:, None] + off[None]).ravel()
            uu = (np.arange(w)[:, None] + off[None]).ravel()
            V, U = np.meshgrid(vv, uu, indexing="ij")
            self._grids[s] = torch.from_numpy(self.calibration.px_to_mm(np.stack([U.ravel(), V.ravel()], 1))).float()
        return self._grids[supersample]

    def indentation_mm(self, supersample: int = 1) -> torch.Tensor:
        """Gel indentation ``[H, W]`` (mm) at each image pixel for the current grasp (0 if released),
        averaged over ``supersample`` x ``supersample`` points per pixel (anti-aliased edges)."""
        h, w = self.calibration.image_size
        if not self.grasped:
            return torch.zeros(h, w)
        s = int(supersample)
        m = torch.from_numpy(self.offset.matrix()).float()
        p = self._pix_mm(s)
        qx = p[:, 0] * m[0, 0] + p[:, 1] * m[0, 1] + m[0, 2]  # gripper point -> object frame
        qz = p[:, 0] * m[1, 0] + p[:, 1] * m[1, 1] + m[1, 2]
        hgt = self.obj.height_mm(qx, qz)
        ind = torch.clamp(hgt + self.press_depth_mm, min=0.0).reshape(h * s, w * s)
        if s > 1:
            ind = ind.reshape(h, s, w, s).mean((1, 3))
        return ind

    def grasp(self) -> None:
        """Close the fingers: re-grasp error, optional slip, this grasp's press depth and width."""
        if self.grasped:
            return
        s = self.regrasp_sigma
        noise = Pose2D(*(self.rng.normal(0.0, [s.x_mm, s.z_mm, s.theta_deg]) if s.norm_mm or s.theta_deg else (0, 0, 0)))
        self.offset = self.offset.compose(noise)
        self.last_slip = Pose2D()
        sl = self.slip
        if sl.probability > 0 and self.rng.uniform() < sl.probability:
            dz = abs(float(self.rng.normal(sl.mean_mm, sl.std_mm)))
            dth = float(self.rng.normal(0.0, sl.theta_std_deg)) if sl.theta_std_deg else 0.0
            # the object slides down (-z) in the gripper: the gripper sits higher (+z) on it
            self.last_slip = Pose2D(0.0, dz, dth)
            self.offset = self.offset.compose(self.last_slip)
        lo, hi = self.press_depth_range_mm
        self.press_depth_mm = float(self.rng.uniform(lo, hi))
        self.width_mm = self.width_nominal_mm + (float(self.rng.normal(0.0, self.width_std_mm)) if self.width_std_mm else 0.0)
        self.grasp_count += 1
        self.grasped = True

    def release(self) -> None:
        self.grasped = False

    def move_relative(self, command: Pose2D) -> None:
        if self.grasped:
            raise HardwareError("the simulated gripper was told to move while grasping; release first")
        self.offset = self.offset.compose(command)


def get_world(context: BuildContext) -> SimWorld:
    """The run's world, created on first use from ``context.task.object`` (shared by sensor and robot)."""
    if WORLD_KEY not in context.shared:
        task: Mapping[str, Any] = context.task or {}
        obj_cfg = task.get("object") if hasattr(task, "get") else None
        if not obj_cfg:
            raise ConfigError(
                f"task {task.get('name', '?')!r} has no 'object' for the simulator; use task=gear, task=block "
                f"or task=key, or add an object: node to the task config"
            )
        calib = context.calibration or SensorCalibration()
        context.shared[WORLD_KEY] = SimWorld(build_object(obj_cfg), calib, context.rng("sim.world"))
    return context.shared[WORLD_KEY]
