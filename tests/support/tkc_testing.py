"""Test helpers importable from any test module (tests/support is on pytest's pythonpath: not tests/, whose tkc/ would shadow an editable install's tkc.shape and tkc.eval)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"


def compose(overrides: list[str] | None = None, config_name: str = "config"):
    """A composed tkc config (dict) as `tkc run OVERRIDES` would see it (:func:`tkc.app.compose`)."""
    from tkc.app import compose as app_compose

    return app_compose(config_name, list(overrides or []))


def run_tkc(args: list[str], cwd: Path, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run the `tkc` console script in a subprocess."""
    exe = Path(sys.executable).with_name("tkc")
    e = {**os.environ, "HYDRA_FULL_ERROR": "0", **(env or {})}
    return subprocess.run([str(exe), *args], cwd=cwd, env=e, capture_output=True, text=True, timeout=timeout)


TEMPLATE = REPO / "plugins" / "tkc-plugin-template"


def install_template(site: Path) -> None:
    """Install the template plugin into ``site`` as a test-local dist-info (real metadata and
    entry points read from its pyproject.toml, no pip)."""
    import shutil
    import tomllib

    shutil.copytree(TEMPLATE / "tkc_template", site / "tkc_template")
    meta = tomllib.loads((TEMPLATE / "pyproject.toml").read_text())["project"]
    info = site / f"tkc_plugin_template-{meta['version']}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {meta['name']}\nVersion: {meta['version']}\n")
    lines = []
    for group, eps in meta["entry-points"].items():
        lines += [f"[{group}]", *(f"{k} = {v}" for k, v in eps.items())]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")


def fake_dist(site: Path, dist: str, entry_points: dict[str, dict[str, str]], files: dict[str, str],
              version: str = "0.1.0") -> None:
    """Write package files and ``<dist>-<version>.dist-info`` into ``site``."""
    for rel, text in files.items():
        p = site / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    lines = []
    for group, eps in entry_points.items():
        lines += [f"[{group}]", *(f"{k} = {v}" for k, v in eps.items()), ""]
    (info / "entry_points.txt").write_text("\n".join(lines))


def gear_pipeline(overrides: list[str]):
    """``(pipeline, sensor image)``: the gear's pipeline with its goal set, as `tkc run OVERRIDES`
    builds it, and one current image of the simulator at the configured fixed offset."""
    from tkc import registry
    from tkc.app import build_rig, obtain_demo, sensor_calibration
    from tkc.pipeline import build_pipeline

    cfg = compose(["task=gear", *overrides])
    calib = sensor_calibration(cfg["sensor"])
    ctx = registry.BuildContext(task=cfg["task"], seed=0, calibration=calib)
    pipe = build_pipeline(cfg, ctx)
    sensor, robot = build_rig(cfg, ctx)
    pipe.set_goal(obtain_demo(cfg["task"], sensor, robot, calib))
    robot.start_trial()
    return pipe, sensor.capture()


def block_texture(seed: int, h: int = 240, w: int = 320):
    """``[h, w, 3]`` uint8: random colours in 8 x 8 px blocks (a frame every descriptor can match)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (h // 8, w // 8, 3)).astype(np.uint8)
    return np.ascontiguousarray(np.kron(small, np.ones((8, 8, 1), np.uint8)))


def blurred_texture(h: int = 120, w: int = 160, seed: int = 0):
    """``[h, w, 3]`` uint8: uniform noise blurred by a 1.5 px Gaussian, stretched to 0-255."""
    import cv2
    import numpy as np

    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 1, (h, w, 3)).astype(np.float32), (0, 0), 1.5)
    img = (img - img.min()) / (img.max() - img.min())
    return (img * 255).astype(np.uint8)


def build_from_config(kind: str, overrides: list[str]):
    """The ``kind`` plugin as the composed config ``overrides`` selects it (no build context)."""
    from tkc import registry

    return registry.build(kind, compose(overrides)[kind], registry.BuildContext())

