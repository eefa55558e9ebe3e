"""The simulated gripper: release, shift, re-grasp with re-grasp error; knows the true offset."""
from __future__ import annotations

from typing import Mapping

from tkc.errors import ConfigError
from tkc.interfaces import Demonstrable, GroundTruth, Robot
from tkc.registry import BuildContext
from tkc.types import Pose2D
from tkc_sim.world import Slip, get_world


def _pose(cfg: Mapping[str, float] | None, what: str) -> Pose2D:
    cfg = dict(cfg or {})
    bad = set(cfg) - {"x_mm", "z_mm", "theta_deg"}
    if bad:
        raise ConfigError(f"robot sim {what} has unknown key(s) {sorted(bad)}; use x_mm, z_mm, theta_deg")
    return Pose2D(float(cfg.get("x_mm", 0.0)), float(cfg.get("z_mm", 0.0)), float(cfg.get("theta_deg", 0.0)))


class SimRobot(Robot, Demonstrable, GroundTruth):
    """Args:
        initial_offset: half-ranges of the uniform random start offset (x_mm, z_mm, theta_deg).
        fixed_offset: if given, start every trial exactly here instead (x_mm, z_mm, theta_deg).
        regrasp_noise: std of the Gaussian re-grasp error (x_mm, z_mm, theta_deg).
        press_depth_mm: [min, max] of the uniform per-grasp press depth, mm.
        width_mm: nominal gripper opening at a grasp, mm (null = the object's ``thickness_mm``).
        width_std_mm: per-grasp Gaussian variation of the opening, mm.
        slip: slip on closing ``{probability, mean_mm, std_mm, theta_std_deg}`` (default none).
    """

    def __init__(self, context: BuildContext, initial_offset: Mapping | None = None,
                 fixed_offset: Mapping | None = None, regrasp_noise: Mapping | None = None,
                 press_depth_mm: tuple[float, float] = (0.45, 0.55), width_mm: float | None = 20.0,
                 width_std_mm: float = 0.05, slip: Mapping | None = None) -> None:
        self.world = get_world(context)
        self.range = _pose(initial_offset or {"x_mm": 5.0, "z_mm": 5.0, "theta_deg": 3.0}, "initial_offset")
        self.fixed = _pose(fixed_offset, "fixed_offset") if fixed_offset else None
        self.world.regrasp_sigma = _pose(regrasp_noise or {"x_mm": 0.05, "z_mm": 0.05, "theta_deg": 0.2}, "regrasp_noise")
        pd = [press_depth_mm] if isinstance(press_depth_mm, (int, float)) else list(press_depth_mm)
        lo, hi = (float(pd[0]), float(pd[-1]))
        if not 0 < lo <= hi:
            raise ConfigError(f"robot sim press_depth_mm must be [min, max] with 0 < min <= max, got {press_depth_mm}")
        self.world.press_depth_range_mm = (lo, hi)
        if width_mm is not None:
            self.world.width_nominal_mm = float(width_mm)
        if width_std_mm < 0:
            raise ConfigError(f"robot sim width_std_mm must be >= 0, got {width_std_mm}")
        self.world.width_std_mm = float(width_std_mm)
        self.world.slip = Slip.from_config(slip)
        self.rng = context.rng("sim.robot")
        self.commands: list[Pose2D] = []

    def grasp(self, width_mm: float) -> None:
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
        self._exact_grasp()

    def true_offset(self) -> Pose2D:
        return self.world.offset
