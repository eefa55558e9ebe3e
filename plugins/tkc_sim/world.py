"""The simulated world: an object that stays where it was grasped, and a gripper whose offset
from the demonstrated grasp is the ground truth dP."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch

from tkc.errors import HardwareError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext
from tkc.types import Pose2D
from tkc_sim.objects import build_object

WORLD_KEY = "tkc_sim.world"


class SimWorld:
    """Object + gripper state.

    Attributes:
        offset: the gripper's true offset from the demonstrated grasp (object frame).
        grasped: whether the fingers hold the object (the gripper cannot shift while grasped).
    """

    def __init__(self, obj: Any, calibration: SensorCalibration, rng: np.random.Generator) -> None:
        self.obj = obj
        self.calibration = calibration
        self.rng = rng
        self.offset = Pose2D()
        self.grasped = False
        self.press_depth_mm = 0.5
        self.regrasp_sigma = Pose2D(0.0, 0.0, 0.0)
        self.press_depth_range_mm = (0.5, 0.5)
        h, w = calibration.image_size
        vv, uu = np.meshgrid(np.arange(h, dtype=np.float64), np.arange(w, dtype=np.float64), indexing="ij")
        self._pix_mm = calibration.px_to_mm(np.stack([uu.ravel(), vv.ravel()], 1))  # [H*W, 2]

    def indentation_mm(self) -> torch.Tensor:
        """Gel indentation ``[H, W]`` (mm) at each image pixel for the current grasp (0 if released)."""
        h, w = self.calibration.image_size
        if not self.grasped:
            return torch.zeros(h, w)
        q = self.offset.apply(self._pix_mm)  # gripper point -> object frame
        hgt = self.obj.height_mm(torch.from_numpy(q[:, 0]).float(), torch.from_numpy(q[:, 1]).float())
        return torch.clamp(hgt + self.press_depth_mm, min=0.0).reshape(h, w)

    def grasp(self) -> None:
        if self.grasped:
            return
        s = self.regrasp_sigma
        noise = Pose2D(*(self.rng.normal(0.0, [s.x_mm, s.z_mm, s.theta_deg]) if s.norm_mm or s.theta_deg else (0, 0, 0)))
        self.offset = self.offset.compose(noise)
        lo, hi = self.press_depth_range_mm
        self.press_depth_mm = float(self.rng.uniform(lo, hi))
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
            from tkc.errors import ConfigError

            raise ConfigError(
                f"task {task.get('name', '?')!r} has no 'object' for the simulator; use task=gear or task=block, "
                f"or add an object: node to the task config"
            )
        calib = context.calibration or SensorCalibration()
        context.shared[WORLD_KEY] = SimWorld(build_object(obj_cfg), calib, context.rng("sim.world"))
    return context.shared[WORLD_KEY]
