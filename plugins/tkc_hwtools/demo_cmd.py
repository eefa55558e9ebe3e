"""``tkc demo``: record a demonstration (goal image, gripper width, keypoints) with the
configured sensor and robot, the simulator included.

    tkc demo --out demos/gear sensor=gelsight_mini robot=franka robot.ip=172.16.0.2 [--grasp-width-mm 30]
    tkc demo --out demos/gear_sim task=gear --keypoints auto --k 3
    tkc demo --out demos/x --keypoints "80,60;240,60"     # or: task (task.keypoints_uv), click (web page)

On a real robot, put the gripper at the demonstrated grasp first (guiding mode or Desk); with
``--grasp-width-mm`` the command closes the gripper on the object itself.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tkc import registry
from tkc.cliargs import ArgumentParser
from tkc.app import build_context, build_rig, settings_of
from tkc.demo import Demonstration, check_keypoints, check_separation, write_image
from tkc.errors import ConfigError, InputError
from tkc.interfaces import Demonstrable, Robot, Sensor
from tkc.keypoints import keypoint_figure, propose_keypoints
from tkc.types import Image

from tkc.fsutil import check_output_dir
from tkc_hwtools.clickui import collect_clicks
from tkc_hwtools.config import add_common, compose_config, parse


KEYPOINTS_APART = "give keypoints that are apart (--keypoints 'u,v;u,v', or --min-separation-px for auto)"


def parse_keypoints(text: str) -> np.ndarray:
    """``"u,v;u,v"`` (or spaces between pairs) -> ``[K, 2]``."""
    pairs = [p for p in text.replace(" ", ";").split(";") if p.strip()]
    try:
        kp = np.array([[float(c) for c in p.split(",")] for p in pairs], dtype=np.float64)
    except ValueError:
        kp = np.zeros((0, 3))
    if kp.ndim != 2 or kp.shape[1:] != (2,) or len(kp) == 0:
        raise InputError(f"--keypoints must be 'auto', 'task', 'click' or pairs like '80,60;240,60', got {text!r}")
    return kp


def grasp_demonstration(robot: Robot, width_mm: float | None, sensor: Sensor | None = None) -> Image | None:
    """Put the gripper at the demonstrated grasp: the simulator goes there itself; a real robot is
    already there (by hand) and, given ``width_mm``, opens and closes on the object at that width.

    Returns the background frame (fingers open, nothing in contact) when the gripper opened
    and a ``sensor`` was given, else None.
    """
    background = None
    if isinstance(robot, Demonstrable) or width_mm is not None:
        robot.release()
        if sensor is not None:
            background = sensor.capture()
    if isinstance(robot, Demonstrable):
        robot.go_to_demonstration()
    elif width_mm is not None:
        robot.grasp(float(width_mm))
    return background


def choose_keypoints(mode: str, image: Image, cfg: dict[str, Any], context: registry.BuildContext,
                     k: int, border_px: float | None, min_separation_px: float | None,
                     click_timeout_s: float = 600.0, echo=print) -> np.ndarray:
    """Keypoints from the command line, the task config, a click web page, or automatic proposal."""
    if mode == "auto":
        desc = registry.build("descriptor", cfg["descriptor"], context)
        return propose_keypoints(desc.describe_one(image), k=k, border_px=border_px, min_separation_px=min_separation_px)
    if mode == "task":
        kp = (cfg.get("task") or {}).get("keypoints_uv")
        if not kp:
            raise ConfigError("--keypoints task needs task.keypoints_uv in the task config")
        return np.asarray(kp, dtype=np.float64)
    if mode == "click":
        return collect_clicks(image, k=k, timeout_s=click_timeout_s, echo=echo)
    return parse_keypoints(mode)


def record_demo(cfg: dict[str, Any], out: Path, keypoints: str = "auto", k: int = 2, border_px: float | None = None,
                min_separation_px: float | None = None, grasp_width_mm: float | None = None,
                sensor: Sensor | None = None, robot: Robot | None = None, echo=print) -> Demonstration:
    """Capture the goal image at the demonstrated grasp and write the demonstration folder ``out``."""
    settings = settings_of(cfg)  # checked once
    context = build_context(settings, out)
    if sensor is None or robot is None:
        sensor, robot = build_rig(settings, context)
    with sensor, robot:
        background = grasp_demonstration(robot, grasp_width_mm, sensor)
        image = sensor.capture()
        width = robot.gripper_width_mm()
        if width is None:
            width = grasp_width_mm
        if width is None:
            raise InputError("the robot does not report its gripper width; give --grasp-width-mm")
        kp = choose_keypoints(keypoints, image, cfg, context, k, border_px, min_separation_px, echo=echo)
    kp = check_keypoints(kp, image.shape[:2], "keypoints")
    check_separation(kp, "keypoints", KEYPOINTS_APART)
    demo = Demonstration(image=image, keypoints_uv=kp, gripper_width_mm=float(width), calibration=context.calibration,
                         task=str((cfg.get("task") or {}).get("name", "")),
                         source="robot" if robot.is_hardware else "sim", background=background)
    from tkc.shape.contact_stats import stamp  # import-inside: scipy (tkc.shape) loads only when a gel calibration is used

    stamp(demo, context)  # which gel calibration (sensor.calibration_file, the simulator's own) it was recorded with
    demo.save(out)
    write_image(out / "keypoints.png", keypoint_figure(image, kp))
    return demo


def main(argv: Sequence[str] | None = None) -> int:
    p = ArgumentParser(prog="tkc demo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                       see_help=False)
    p.add_argument("--out", required=True, help="demonstration folder to write (demo.json, goal.png, keypoints.png)")
    p.add_argument("--keypoints", default="auto", help="auto (default), task, click, or 'u,v;u,v' pixel pairs")
    p.add_argument("--k", type=int, default=2, help="number of keypoints for auto/click (default 2)")
    p.add_argument("--border-px", type=float, default=None, help="auto: least distance from the border (px)")
    p.add_argument("--min-separation-px", type=float, default=None, help="auto: least distance between keypoints (px)")
    p.add_argument("--grasp-width-mm", type=float, default=None,
                   help="real robot: close the gripper on the object at this width before capturing")
    add_common(p)
    a = parse(p, sys.argv[1:] if argv is None else argv)
    out = Path(a.out)
    if a.keypoints not in ("auto", "task", "click"):  # given pairs: checked before the robot moves
        check_separation(parse_keypoints(a.keypoints), "keypoints", KEYPOINTS_APART)
    if (out / "demo.json").exists():
        raise InputError(f"{str(out)!r} already holds a demonstration; choose another --out or remove it")

    check_output_dir(out, "--out demonstration folder")  # before the robot moves
    cfg = compose_config(a.overrides, a.config_dir)
    demo = record_demo(cfg, out, a.keypoints, a.k, a.border_px, a.min_separation_px, a.grasp_width_mm)
    kp = "; ".join(f"({u:.0f}, {v:.0f})" for u, v in demo.keypoints_uv)
    print(f"tkc demo: wrote {out} (task {demo.task!r}, width {demo.gripper_width_mm:.2f} mm, keypoints {kp}); "
          f"picture: {out / 'keypoints.png'}")
    print(f"use it with: tkc run task.demo={out} {' '.join(a.overrides)}".rstrip())
    return 0
