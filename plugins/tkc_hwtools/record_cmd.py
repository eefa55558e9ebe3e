"""``tkc record``: record an evaluation dataset on the configured sensor and robot with the
paper's protocol: from the demonstrated grasp, random offsets uniform in +-RANGE mm in x and z
(and +-THETA deg), one tactile image per trial, the true dP from the robot's kinematics (the
simulator's ground truth in simulation). Format: :mod:`tkc.eval.dataset`.

    tkc record --out datasets/gear_robot --demo demos/gear sensor=gelsight_mini robot=franka robot.ip=172.16.0.2
    tkc record --out /tmp/gear_sim --trials 20 task=gear          # the same in the simulator

The object must stay where it is while the gripper is open (a fixture), as in the paper.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tkc.cliargs import ArgumentParser
from tkc.app import build_context, build_rig, obtain_demo, settings_of
from tkc.demo import Demonstration
from tkc.errors import ConfigError, InputError
from tkc.interfaces import Demonstrable, GroundTruth, KinematicOffset, Robot, Sensor, truth_observed
from tkc.types import Pose2D

from tkc.eval.dataset import DatasetWriter
from tkc.fsutil import check_output_dir
from tkc_hwtools.config import add_common, compose_config, parse


def pose_root(p: Pose2D, n: int) -> Pose2D:
    """The rigid motion whose ``n``-fold composition is ``p`` (same rotation centre, 1/n of the angle)."""
    if n <= 1:
        return p
    th = math.radians(p.theta_deg)
    if abs(th) < 1e-12:
        return Pose2D(p.x_mm / n, p.z_mm / n, 0.0)
    r = Pose2D(0, 0, p.theta_deg).matrix()[:2, :2]
    fixed = np.linalg.solve(np.eye(2) - r, [p.x_mm, p.z_mm])
    rn = Pose2D(0, 0, p.theta_deg / n).matrix()[:2, :2]
    t = (np.eye(2) - rn) @ fixed
    return Pose2D(float(t[0]), float(t[1]), p.theta_deg / n)


def move_split(robot: Robot, step: Pose2D, max_step_mm: float, max_step_deg: float) -> None:
    """Move by ``step`` in equal parts no larger than the limits (the robot is released)."""
    n = max(1, math.ceil(step.norm_mm / max_step_mm - 1e-9), math.ceil(abs(step.theta_deg) / max_step_deg - 1e-9))
    part = pose_root(step, n)
    for _ in range(n):
        robot.move_relative(part)


def true_offset(robot: Robot, commanded: Pose2D, sensor: Sensor | None = None) -> tuple[Pose2D, str]:
    """dP of the current grasp and where it came from (the simulator's truth only where ``sensor``
    images the simulated world, :func:`tkc.interfaces.truth_observed`)."""
    if isinstance(robot, GroundTruth) and (sensor is None or truth_observed(sensor, robot)):
        return robot.true_offset(), "simulator"
    if isinstance(robot, KinematicOffset):
        return robot.plane_offset(), "kinematics"
    return commanded, "commanded"


def record(cfg: dict[str, Any], out: Path, trials: int, range_mm: float, theta_deg: float,
           max_step_mm: float = 4.0, max_step_deg: float = 10.0, overwrite: bool = False,
           sensor: Sensor | None = None, robot: Robot | None = None, echo=print) -> Path:
    """Record ``trials`` images at random offsets from the demonstrated grasp into ``out``."""
    settings = settings_of(cfg)  # checked once
    context = build_context(settings, out)
    if sensor is None or robot is None:
        sensor, robot = build_rig(settings, context)
    task = settings.task
    if not task.demo and not isinstance(robot, Demonstrable):
        raise ConfigError("tkc record on a real robot needs a demonstration: record one with 'tkc demo --out DEMO', "
                          "leave the gripper at that grasp, and pass --demo DEMO (or task.demo=DEMO)")
    rng = context.rng("record")
    with sensor, robot:
        demo: Demonstration = obtain_demo(task, sensor, robot, context.calibration)
        width = float(demo.gripper_width_mm)
        if isinstance(robot, Demonstrable):
            robot.go_to_demonstration()
        else:
            robot.grasp(width)  # the gripper is at the demonstrated grasp: hold the object there
        if isinstance(robot, KinematicOffset):
            robot.set_reference()
        # what produced the images: the simulator's renderer, or a real (or replayed) sensor
        source = "sim" if not robot.is_hardware and truth_observed(sensor, robot) else "robot"
        extra = {"protocol": {"trials": trials, "range_mm": range_mm, "theta_deg": theta_deg, "seed": context.seed,
                              "sensor": cfg["sensor"].get("name"), "robot": cfg["robot"].get("name")},
                 "recorded_by": "tkc record"}
        writer = DatasetWriter(out, demo, source=source, extra=extra, overwrite=overwrite)
        current = Pose2D()
        try:
            for i in range(trials):
                target = Pose2D(*(rng.uniform(-1, 1, 3) * [range_mm, range_mm, theta_deg]))
                robot.release()
                move_split(robot, current.inverse().compose(target), max_step_mm, max_step_deg)
                robot.grasp(width)
                image = sensor.capture()
                truth, where = true_offset(robot, target, sensor)
                current = truth  # the next move starts from where the gripper really is
                writer.add(image, truth)
                echo(f"trial {i}: commanded ({target.x_mm:+.3f}, {target.z_mm:+.3f}, {target.theta_deg:+.2f}), "
                     f"true dP ({truth.x_mm:+.3f}, {truth.z_mm:+.3f}, {truth.theta_deg:+.2f}) from the {where}")
            robot.release()
            move_split(robot, current.inverse(), max_step_mm, max_step_deg)
            robot.grasp(width)
        finally:
            writer.close()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = ArgumentParser(prog="tkc record", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                       see_help=False)
    p.add_argument("--out", required=True, help="new dataset folder")
    p.add_argument("--demo", default=None, help="demonstration folder (default task.demo; the simulator records one)")
    p.add_argument("--trials", "-n", type=int, default=50, help="number of images (default 50)")
    p.add_argument("--range-mm", type=float, default=5.0, help="offsets uniform in +-RANGE mm in x and z (default 5)")
    p.add_argument("--theta-deg", type=float, default=0.0, help="and +-THETA deg (default 0, as in the paper)")
    p.add_argument("--max-step-mm", type=float, default=4.0, help="split moves into steps no larger than this")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset in --out")
    add_common(p)
    a = parse(p, sys.argv[1:] if argv is None else argv)
    if a.trials < 1 or a.range_mm < 0 or a.theta_deg < 0 or a.max_step_mm <= 0:
        raise InputError("--trials must be >= 1, --range-mm and --theta-deg non-negative, --max-step-mm positive")

    check_output_dir(a.out, "--out dataset folder")  # before the robot moves
    overrides = list(a.overrides) + ([f"task.demo={a.demo}"] if a.demo else [])
    cfg = compose_config(overrides, a.config_dir)
    out = record(cfg, Path(a.out), a.trials, a.range_mm, a.theta_deg, a.max_step_mm, overwrite=a.overwrite)
    print(f"tkc record: wrote {a.trials} trials to {out}; evaluate with: tkc eval dataset={out}")
    return 0
