"""``tkc calibrate``: measure mm/px per axis, the image-to-gripper axes and the rotation centre
on the real setup (or in the simulator), and write them into a sensor config.

With an object grasped at the reference pose, the gripper releases, moves by known small
offsets (+-x, +-z, +-theta), re-grasps and captures; the configured pipeline finds where the
keypoints went; the fit (:mod:`tkc_hwtools.calibration_fit`) explains those motions and
reports its residuals. The offsets come from the robot's kinematics where it reports them.

    tkc calibrate sensor=gelsight_mini robot=franka robot.ip=172.16.0.2 --grasp-width-mm 30
    tkc run --config-dir conf_local sensor=gelsight_mini_calibrated ...
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tkc.cliargs import ArgumentParser
from tkc.app import build_context, build_rig, settings_of
from tkc.demo import Demonstration, write_image
from tkc.errors import InputError
from tkc.geometry import SensorCalibration
from tkc.interfaces import KinematicOffset, Robot, Sensor
from tkc.keypoints import keypoint_figure, propose_keypoints
from tkc.pipeline import Pipeline, build_pipeline
from tkc.types import Pose2D

from tkc.fsutil import check_output_file
from tkc_hwtools.calibration_fit import CalibrationFit, Observation, calibration_moves, fit_calibration
from tkc_hwtools.config import add_common, compose_config, parse
from tkc_hwtools.demo_cmd import grasp_demonstration


def robot_offset(robot: Robot, commanded: Pose2D) -> Pose2D:
    """The gripper's offset from the reference grasp: kinematics if the robot reports it, else the command."""
    return robot.plane_offset() if isinstance(robot, KinematicOffset) else commanded


def regrasp_at(robot: Robot, command: Pose2D, width_mm: float) -> None:
    robot.release()
    robot.move_relative(command)
    robot.grasp(width_mm)


def collect(sensor: Sensor, robot: Robot, pipeline: Pipeline, moves: list[Pose2D], k: int, width_mm: float | None,
            out: Path | None = None, echo=print) -> tuple[list[Observation], Demonstration]:
    """Run the calibration motions; returns the observations and the reference 'demonstration'."""
    grasp_demonstration(robot, width_mm)
    if isinstance(robot, KinematicOffset):
        robot.set_reference()
    width = robot.gripper_width_mm() if width_mm is None else width_mm
    if width is None:
        raise InputError("the robot does not report its gripper width; give --grasp-width-mm")
    ref = sensor.capture()
    h, w = ref.shape[:2]
    px = SensorCalibration(mm_per_px=(1.0, 1.0), center_px=((w - 1) / 2, (h - 1) / 2), axes=((1, 0), (0, 1)),
                           image_size=(h, w))
    kp = propose_keypoints(pipeline.descriptor.describe_one(ref), k=k, border_px=0.15 * min(h, w),
                           min_separation_px=0.2 * min(h, w))
    demo = Demonstration(ref, kp, float(width), calibration=px, source="calibration")
    pipeline.set_goal(demo)
    if out is not None:
        write_image(out / "calibration_reference.png", keypoint_figure(ref, kp))
    obs = []
    for i, move in enumerate(moves):
        regrasp_at(robot, move, float(width))
        offset = robot_offset(robot, move)
        est = pipeline.estimate(sensor.capture())
        m = est.matches
        shift = np.median(m.current_uv - m.goal_uv, axis=0)
        echo(f"move {i}: gripper ({offset.x_mm:+.3f} mm, {offset.z_mm:+.3f} mm, {offset.theta_deg:+.2f} deg) -> "
             f"image shift ({shift[0]:+.2f}, {shift[1]:+.2f}) px, scores {np.array2string(m.scores, precision=2)}")
        obs.append(Observation(offset, m.goal_uv.copy(), m.current_uv.copy()))
        back = robot_offset(robot, move).inverse()
        regrasp_at(robot, back, float(width))
    return obs, demo


def sensor_yaml(sensor_cfg: dict[str, Any], calib: SensorCalibration, fit: CalibrationFit, existing: Path | None) -> str:
    """YAML text of the sensor option with the new calibration (other keys kept)."""
    from omegaconf import OmegaConf

    node: dict[str, Any] = dict(sensor_cfg)
    if existing is not None and existing.is_file():
        node = OmegaConf.to_container(OmegaConf.load(existing), resolve=False)  # type: ignore[assignment]
    node["calibration"] = {
        "mm_per_px": [round(v, 6) for v in calib.mm_per_px],
        "center_px": [round(v, 2) for v in calib.center_px],
        "axes": [[round(v, 5) for v in row] for row in calib.axes],
        "image_size": list(calib.image_size),
    }
    head = (f"# calibration written by tkc calibrate on {_dt.datetime.now().isoformat(timespec='seconds')}: "
            f"residual RMS {fit.rms_px:.3f} px = {fit.rms_mm:.4f} mm over {len(fit.residual_px)} re-grasps\n")
    return head + OmegaConf.to_yaml(OmegaConf.create(node))


def main(argv: Sequence[str] | None = None) -> int:
    p = ArgumentParser(prog="tkc calibrate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                       see_help=False)
    p.add_argument("--step-mm", type=float, default=1.5, help="translation of each calibration move (default 1.5 mm)")
    p.add_argument("--step-deg", type=float, default=5.0, help="rotation of the rotation moves (default 5 deg; 0 = none)")
    p.add_argument("--repeats", type=int, default=1, help="repeat the set of moves (default 1)")
    p.add_argument("--k", type=int, default=5, help="keypoints tracked (default 5)")
    p.add_argument("--grasp-width-mm", type=float, default=None, help="grasp width; default: the width the gripper holds now")
    p.add_argument("--no-snap", action="store_true", help="keep the fitted axes instead of snapping to the nearest axis flip")
    p.add_argument("--write", default=None,
                   help="sensor config YAML to write or update (default conf_local/sensor/<sensor>_calibrated.yaml)")
    add_common(p)
    a = parse(p, sys.argv[1:] if argv is None else argv)
    if a.step_mm <= 0 or a.step_deg < 0 or a.k < 2:
        raise InputError("--step-mm must be positive, --step-deg non-negative and --k at least 2")
    cfg = compose_config(a.overrides, a.config_dir)
    sensor_name = str(cfg["sensor"].get("name", "sensor"))
    path = Path(a.write) if a.write else Path("conf_local") / "sensor" / f"{sensor_name}_calibrated.yaml"

    check_output_file(path, "calibration file")  # before the robot moves
    settings = settings_of(cfg)  # checked once
    context = build_context(settings, path.parent)
    pipeline = build_pipeline(settings, context)
    sensor, robot = build_rig(settings, context)
    moves = calibration_moves(a.step_mm, a.step_deg, a.repeats)
    with sensor, robot:
        obs, demo = collect(sensor, robot, pipeline, moves, a.k, a.grasp_width_mm, out=path.parent)
    fit = fit_calibration(obs, demo.image_size, snap_deg=None if a.no_snap else 15.0)
    c = fit.calibration
    print(f"mm_per_px: u {c.mm_per_px[0]:.5f}, v {c.mm_per_px[1]:.5f}   center_px: ({c.center_px[0]:.1f}, "
          f"{c.center_px[1]:.1f})   axes: {np.round(c.axes_matrix, 4).tolist()}"
          f"{' (snapped)' if fit.snapped else ''}   det(axes) {c.handedness:+.0f}")
    for i, (o, rp, rm) in enumerate(zip(obs, fit.residual_px, fit.residual_mm)):
        print(f"  move {i}: ({o.offset.x_mm:+.2f}, {o.offset.z_mm:+.2f}, {o.offset.theta_deg:+.2f})  residual {rp:.3f} px"
              f" = {rm:.4f} mm")
    print(f"residual RMS {fit.rms_px:.3f} px = {fit.rms_mm:.4f} mm; {fit.dropped} match(es) dropped as outliers")
    path.write_text(sensor_yaml(cfg["sensor"], c, fit, path if path.exists() else None))
    report = {"calibration": c.as_dict(), "rms_px": fit.rms_px, "rms_mm": fit.rms_mm, "dropped": fit.dropped,
              "snapped": fit.snapped, "raw_axes": np.asarray(fit.raw_axes).round(5).tolist(),
              "moves": [{"offset": o.offset.as_dict(), "residual_px": rp, "goal_uv": o.goal_uv.round(3).tolist(),
                         "current_uv": o.current_uv.round(3).tolist()} for o, rp in zip(obs, fit.residual_px)]}
    path.with_suffix(".report.json").write_text(json.dumps(report, indent=2))
    print(f"wrote {path} (report {path.with_suffix('.report.json')}); use it with: "
          f"tkc run --config-dir {path.parent.parent} sensor={path.stem} ...")
    return 0
