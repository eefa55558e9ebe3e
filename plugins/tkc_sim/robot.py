"""The simulated gripper: release, shift, re-grasp with re-grasp error; knows the true offset."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Union

from tkc.errors import ConfigError
from tkc.interfaces import Demonstrable, GroundTruth, Robot
from tkc.registry import BuildContext
from tkc.settings import Range, checked, opt
from tkc.types import Pose2D
from tkc_sim.world import TASK_NODES, Slip, get_world


@dataclass(frozen=True)
class Offset:
    """An in-plane offset ``{x_mm, z_mm, theta_deg}`` (config: ``robot.fixed_offset``)."""

    x_mm: float = 0.0
    z_mm: float = 0.0
    theta_deg: float = 0.0

    def pose(self) -> Pose2D:
        return Pose2D(self.x_mm, self.z_mm, self.theta_deg)


@dataclass(frozen=True)
class Spread:
    """Half-ranges or standard deviations per axis, each >= 0 (``robot.initial_offset``,
    ``robot.regrasp_noise``)."""

    x_mm: float = opt(0.0, ge=0)
    z_mm: float = opt(0.0, ge=0)
    theta_deg: float = opt(0.0, ge=0)

    def pose(self) -> Pose2D:
        return Pose2D(self.x_mm, self.z_mm, self.theta_deg)


@dataclass(frozen=True)
class Tilt:
    """A grasp's tilt ``{x_deg, z_deg}`` about the gripper's x and z axes (``robot.press_tilt_deg``)."""

    x_deg: float = opt(0.0, ge=-30, le=30)
    z_deg: float = opt(0.0, ge=-30, le=30)


_Depth = Annotated[float, Range(gt=0)]


class SimRobot(Robot, Demonstrable, GroundTruth):
    """Args:
        initial_offset: half-ranges of the uniform random start offset (x_mm, z_mm, theta_deg).
        fixed_offset: if given, start every trial exactly here instead (x_mm, z_mm, theta_deg).
        regrasp_noise: std of the Gaussian re-grasp error (x_mm, z_mm, theta_deg).
        press_depth_mm: [min, max] of the uniform per-grasp press depth, mm.
        width_mm: nominal gripper opening at a grasp, mm (null = the object's ``thickness_mm``).
        width_std_mm: per-grasp Gaussian variation of the opening, mm.
        slip: slip on closing ``{probability, mean_mm, std_mm, theta_std_deg}`` (default none).
        press_tilt_deg: tilt of the object's face in every grasp but the demonstration's
            ``{x_deg, z_deg}`` (about the gripper's x and z axes; default none).
    """

    task_nodes = TASK_NODES  # task.object: checked in the config's one pass (tkc.settings.validate)

    @checked("robot")
    def __init__(self, context: BuildContext, initial_offset: Spread = Spread(5.0, 5.0, 3.0),
                 fixed_offset: Offset | None = None, regrasp_noise: Spread = Spread(0.05, 0.05, 0.2),
                 press_depth_mm: Union[_Depth, tuple[_Depth, _Depth]] = (0.45, 0.55),
                 width_mm: Annotated[float, Range(gt=0)] | None = None,
                 width_std_mm: Annotated[float, Range(ge=0)] = 0.05, slip: Slip | None = None,
                 press_tilt_deg: Tilt | None = None) -> None:
        self.world = get_world(context)
        self.range = initial_offset.pose()
        self.fixed = fixed_offset.pose() if fixed_offset else None
        self.world.regrasp_sigma = regrasp_noise.pose()
        lo, hi = (press_depth_mm, press_depth_mm) if isinstance(press_depth_mm, float) else press_depth_mm
        if not lo <= hi:
            raise ConfigError(f"robot.press_depth_mm must be [min, max] with 0 < min <= max, got {list(press_depth_mm)}")
        self.world.press_depth_range_mm = (lo, hi)
        if width_mm is not None:
            self.world.width_nominal_mm = width_mm
        self.world.width_std_mm = width_std_mm
        self.world.slip = slip or Slip()
        self.tilt = (press_tilt_deg.x_deg, press_tilt_deg.z_deg) if press_tilt_deg else (0.0, 0.0)
        self.rng = context.rng("sim.robot")
        self.commands: list[Pose2D] = []

    def grasp(self, width_mm: float) -> None:
        self.world.tilt_deg = self.tilt
        self.world.grasp()

    def release(self) -> None:
        self.world.release()

    def move_relative(self, command: Pose2D) -> None:
        self.commands.append(command)
        self.world.move_relative(command)

    def gripper_width_mm(self) -> float:
        return self.world.width_mm

    def go_to_demonstration(self) -> None:
        self.world.release()
        self.world.offset = Pose2D()
        self.world.tilt_deg = (0.0, 0.0)
        self._exact_grasp()

    def _exact_grasp(self) -> None:
        """Grasp without re-grasp error or slip (the trial's start offset is exact)."""
        w = self.world
        saved = w.regrasp_sigma, w.slip
        w.regrasp_sigma, w.slip = Pose2D(), Slip()
        try:
            w.grasp()
        finally:
            w.regrasp_sigma, w.slip = saved

    def start_trial(self) -> None:
        self.world.release()
        if self.fixed is not None:
            self.world.offset = self.fixed
        else:
            r = self.range
            self.world.offset = Pose2D(*self.rng.uniform(-1, 1, 3) * [r.x_mm, r.z_mm, r.theta_deg])
        self.world.tilt_deg = self.tilt
        self._exact_grasp()

    def true_offset(self) -> Pose2D:
        return self.world.offset

    def observed_by(self, sensor: object) -> bool:
        """True when ``sensor`` renders this robot's world (the simulated sensor of the same run);
        a real or replay sensor's images are not of it (:func:`tkc.interfaces.truth_observed`)."""
        return getattr(sensor, "world", None) is self.world

    def true_press(self) -> dict[str, float]:
        """This grasp's press depth (mm: how far the object's top face is pushed into the gel at
        the sensor's centre) and tilt (deg), as the run log's ``true_*`` fields."""
        w = self.world
        return {"true_press_depth_mm": round(w.press_depth_mm, 4), "true_tilt_x_deg": round(w.tilt_deg[0], 2),
                "true_tilt_z_deg": round(w.tilt_deg[1], 2)}
