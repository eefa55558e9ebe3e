"""Generate an evaluation dataset in the simulator with the paper's protocol (Sec. V-A):
the gripper at the demonstrated grasp, then N grasps at offsets uniform in +-5 mm in x and z
(and optionally +-theta degrees), one tactile image each, with the true offset from the
simulator."""
from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any, Callable, Mapping

from tkc import registry
from tkc.app import build_context, build_rig, obtain_demo, settings_of
from tkc.errors import ConfigError
from tkc.eval.dataset import DatasetWriter
from tkc.eval.evaluate import progress_bar
from tkc.interfaces import Demonstrable, GroundTruth, no_truth_reason


def _git_commit(path: Path) -> str:
    try:
        r = subprocess.run(["git", "-C", str(path), "log", "-1", "--format=%h %cI", "--", "plugins/tkc_sim"],
                           capture_output=True, text=True, timeout=5)
        out = r.stdout.strip()
        d = subprocess.run(["git", "-C", str(path), "status", "--porcelain", "--", "plugins/tkc_sim"],
                           capture_output=True, text=True, timeout=5)
        return out + (" +uncommitted changes" if d.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


def renderer_info(sensor: Any, sensor_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """What rendered the images: the sensor class, its renderer class and options, the tkc_sim
    version and (in a git checkout) the last commit touching the simulator."""
    mod = type(sensor).__module__.split(".")[0]
    info: dict[str, Any] = {"sensor": f"{type(sensor).__module__}.{type(sensor).__qualname__}",
                            "options": {k: v for k, v in dict(sensor_cfg).items() if k != "calibration"}}
    r = getattr(sensor, "renderer", None)
    if r is not None:
        info["renderer"] = f"{type(r).__module__}.{type(r).__qualname__}"
        for attr in ("version", "VERSION", "name"):
            if hasattr(r, attr):
                info["renderer_version"] = str(getattr(r, attr))
                break
    try:
        from importlib import metadata

        info["package"] = f"{mod} (tkc {metadata.version('tkc')})"
    except Exception:
        info["package"] = mod
    repo = Path(__file__).resolve().parents[2]  # tkc/eval/generate.py -> the checkout, if any
    if (repo / ".git").exists():
        info["sim_commit"] = _git_commit(repo)
    return info


def generate(cfg: Mapping[str, Any], out: str | Path, trials: int, range_mm: float = 5.0, theta_deg: float = 0.0,
             overwrite: bool = False, progress: Any = "auto", echo: Callable[[str], Any] = print) -> Path:
    """Write a dataset of ``trials`` simulated grasps to ``out``.

    Args:
        cfg: a composed tkc config (task, sensor, robot, seed); the robot must be a simulator
            (Demonstrable and GroundTruth).
        range_mm: half-range of the uniform x and z offsets, mm (the paper: 5).
        theta_deg: half-range of the uniform in-plane angle, degrees (the paper: 0).
    """
    if trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {trials}")
    for flag, v in (("--range-mm", range_mm), ("--theta-deg", theta_deg)):
        if v < 0:
            raise ConfigError(f"{flag} must be >= 0, got {v} (--range-mm and --theta-deg are half-ranges)")
    cfg = dict(cfg)
    robot_cfg = dict(cfg["robot"])
    robot_cfg["initial_offset"] = {"x_mm": float(range_mm), "z_mm": float(range_mm), "theta_deg": float(theta_deg)}
    robot_cfg["fixed_offset"] = None
    cfg["robot"] = robot_cfg
    settings = settings_of(cfg)  # checked once
    context = build_context(settings, out)
    calib = context.calibration
    registry.seed_everything(context.seed)
    sensor, robot = build_rig(settings, context)
    if robot.is_hardware or not isinstance(robot, (Demonstrable,)) or not isinstance(robot, GroundTruth):
        raise ConfigError(
            f"robot {robot.name!r} is not a simulator with ground truth; 'tkc dataset' generates in simulation "
            f"(robot=sim). Record a dataset on the robot with the hardware tools instead"
        )
    why = no_truth_reason(sensor, robot)
    if why:  # the simulator's offsets are not of this sensor's frames: no dataset of them
        raise ConfigError(
            f"{why}, so 'tkc dataset' has no true offsets for its frames; generate with sensor=sim, or make a "
            f"dataset of real frames with 'tkc record' or 'tkc dataset OUT --bag BAG --offsets CSV --demo DEMO'"
        )
    extra = {"protocol": {"x_mm": [-range_mm, range_mm], "z_mm": [-range_mm, range_mm],
                          "theta_deg": [-theta_deg, theta_deg], "distribution": "uniform", "trials": int(trials),
                          "seed": settings.seed},
             "renderer": renderer_info(sensor, cfg["sensor"])}
    with sensor, robot:
        demo = obtain_demo(settings.task, sensor, robot, calib)
        demo.source = "sim"
        with DatasetWriter(out, demo, source="sim", extra=extra, overwrite=overwrite) as w, \
                progress_bar(trials, f"dataset {demo.task}", progress) as bar:
            for _ in range(int(trials)):
                robot.start_trial()
                image = sensor.capture()
                w.add(image, robot.true_offset())
                bar.update(1)
    echo(f"dataset: {trials} trials of task {demo.task!r} (x, z uniform in +-{range_mm} mm, theta in +-{theta_deg} deg, "
         f"seed {context.seed}) -> {out}")
    return Path(out)
