"""The simulated world: an object that stays where it was grasped, and a gripper whose offset
from the demonstrated grasp is the ground truth dP.

Re-grasp physics: each closing of the gripper adds a Gaussian error (x, z, theta) in the gripper
frame, optionally a slip of the object along gravity (-z in the gripper frame, i.e. the offset
grows in +z), and draws this grasp's press depth and finger opening.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch
import torch.nn.functional as F

from tkc.errors import ConfigError, HardwareError
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext
from tkc.settings import opt, validate_node
from tkc.types import Pose2D
from tkc_sim.objects import build_object, object_schema

#: the task nodes the simulator reads, each with its schema (``tkc.settings.validate`` checks them)
TASK_NODES = {"object": object_schema}

WORLD_KEY = "tkc_sim.world"


@dataclass
class Slip:
    """Slip on closing: with ``probability`` the object slides ``|N(mean_mm, std_mm)|`` down
    (gripper -z) and turns by ``N(0, theta_std_deg)``."""

    probability: float = opt(0.0, "chance of a slip per closing", ge=0, le=1)
    mean_mm: float = opt(0.0, "mean slide, mm")
    std_mm: float = opt(0.0, "std of the slide, mm", ge=0)
    theta_std_deg: float = opt(0.0, "std of the turn, deg", ge=0)

    @staticmethod
    def from_config(cfg: Mapping[str, Any] | None) -> "Slip":
        """``{probability, mean_mm, std_mm, theta_std_deg}`` checked against the fields (``robot.slip``)."""
        return validate_node(Slip, cfg, "robot.slip")


class SimWorld:
    """Object + gripper state.

    Attributes:
        offset: the gripper's true offset from the demonstrated grasp (object frame).
        grasped: whether the fingers hold the object (the gripper cannot shift while grasped).
        grasp_count: closings so far (the sensor starts a new capture state at each).
        press_depth_mm / width_mm: this grasp's press depth and finger opening.
        tilt_deg: this grasp's tilt of the object's face (about the gripper's x and z axes, deg;
            the face rises towards +z by tan(tilt_x) mm per mm, towards +x by tan(tilt_z)).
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
        self.tilt_deg = (0.0, 0.0)  # this grasp's tilt of the object's face about the gripper's x, z axes
        self._grids: dict[str, torch.Tensor] = {}

    def _pix_mm(self, margin: int = 0) -> torch.Tensor:
        """Gripper-plane mm ``[(H + 2m) * (W + 2m), 2]`` of the pixel centres, ``m = margin`` pixels
        beyond each image border."""
        key = f"grid{margin}"
        if key not in self._grids:
            h, w = self.calibration.image_size
            vv, uu = np.meshgrid(np.arange(-margin, h + margin, dtype=np.float64),
                                 np.arange(-margin, w + margin, dtype=np.float64), indexing="ij")
            self._grids[key] = torch.from_numpy(self.calibration.px_to_mm(np.stack([uu.ravel(), vv.ravel()], 1))).float()
        return self._grids[key]

    def _sub_mm(self, s: int) -> torch.Tensor:
        """mm offsets ``[s*s, 2]`` of an s x s grid of sub-pixel centres around a pixel centre."""
        key = f"sub{s}"
        if key not in self._grids:
            off = (np.arange(s) + 0.5) / s - 0.5
            dv, du = np.meshgrid(off, off, indexing="ij")
            c = self.calibration
            d = c.px_to_mm(np.stack([du.ravel(), dv.ravel()], 1) + np.asarray(c.center_px)) - c.px_to_mm(np.asarray([c.center_px]))
            self._grids[key] = torch.from_numpy(d).float()
        return self._grids[key]

    def _height(self, p: torch.Tensor) -> torch.Tensor:
        """Object height (mm) under gripper-plane points ``[N, 2]`` for the current offset."""
        m = torch.from_numpy(self.offset.matrix()).float()
        qx = p[:, 0] * m[0, 0] + p[:, 1] * m[0, 1] + m[0, 2]  # gripper point -> object frame
        qz = p[:, 0] * m[1, 0] + p[:, 1] * m[1, 1] + m[1, 2]
        h = self.obj.height_mm(qx, qz)
        if any(self.tilt_deg):  # a tilted grasp: the face rises towards +z by tan(tilt_x), towards +x by tan(tilt_z)
            tx, tz = (math.tan(math.radians(t)) for t in self.tilt_deg)
            h = h + tx * p[:, 1] + tz * p[:, 0]
        return h

    def indentation_mm(self, supersample: int = 1, margin: int = 0) -> torch.Tensor:
        """Gel indentation ``[H + 2m, W + 2m]`` (mm) at each image pixel and ``m = margin`` pixels
        beyond each border, for the current grasp (0 if released).

        With ``supersample`` s > 1, pixels whose 3x3 neighbourhood is not uniform (edges, slopes)
        are averaged over s x s sub-pixel samples: anti-aliased edges at a fraction of the cost.
        """
        h, w = self.calibration.image_size
        h, w = h + 2 * margin, w + 2 * margin
        if not self.grasped:
            return torch.zeros(h, w)
        p = self._pix_mm(margin)
        ind = torch.clamp(self._height(p) + self.press_depth_mm, min=0.0)
        s = int(supersample)
        if s > 1:
            img = ind.reshape(1, 1, h, w)
            spread = F.max_pool2d(img, 3, 1, 1) + F.max_pool2d(-img, 3, 1, 1)
            edge = torch.nonzero(spread.reshape(-1) > 1e-5).reshape(-1)
            if len(edge):
                sub = (p[edge][:, None, :] + self._sub_mm(s)[None]).reshape(-1, 2)
                vals = torch.clamp(self._height(sub) + self.press_depth_mm, min=0.0).reshape(len(edge), s * s)
                ind = ind.clone()
                ind[edge] = vals.mean(1)
        return ind.reshape(h, w)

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
                f"task {task.get('name', '?')!r} has no simulator object (task.object is null); the simulated sensor "
                f"and robot need one: drop a task.object=null override, give task.object (e.g. task=heightmap "
                f"task.object.path=PART.png task.object.mm_per_px=0.05), or run a real sensor and robot with "
                f"task.demo=DEMO"
            )
        calib = context.calibration or SensorCalibration()
        context.shared[WORLD_KEY] = SimWorld(build_object(obj_cfg), calib, context.rng("sim.world"))
    return context.shared[WORLD_KEY]
