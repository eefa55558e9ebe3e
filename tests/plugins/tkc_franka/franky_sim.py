"""Start and stop protocol-level Franka simulators (franky-sim, franka-sim) on loopback, by PID.

Both speak the real libfranka network protocol (ports 1337 arm, 1338 gripper). franky-sim runs
the happy paths; franka-sim (``--enforce-motion-limits``) raises real reflexes and answers a
grasp of nothing with failure, for the error paths. .ci/franky_sim.sh installs both, each in
its own venv (franka-sim pins numpy 1.26).
"""
from __future__ import annotations

import os
import random
import re
import shutil
import socket
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
CACHES = [REPO / ".ci-cache", Path("/tmp/tkc-ci-cache")]
CANDIDATES = [c / "franky-sim-venv" / "bin" / "franky-sim" for c in CACHES]
#: franka-sim's server, bound to one address (its own CLI binds 0.0.0.0)
FRANKA_SIM_SERVER = (
    "import sys; from franka_sim import FrankaSimServer; "
    "FrankaSimServer(host=sys.argv[1], enforce_motion_limits=True).start()"
)


def find_franky_sim() -> str | None:
    """$TKC_FRANKY_SIM, then franky-sim on PATH, then the venvs .ci/franky_sim.sh creates."""
    env = os.environ.get("TKC_FRANKY_SIM")
    if env:
        return env if Path(env).exists() else None
    found = shutil.which("franky-sim")
    if found:
        return found
    return next((str(p) for p in CANDIDATES if p.exists()), None)


def find_franka_sim() -> tuple[str, Path] | None:
    """(python of the franka-sim venv, franky-sim's FR3 MJCF) or None if either is missing."""
    env = os.environ.get("TKC_FRANKA_SIM_PYTHON")
    pythons = [Path(env)] if env else [c / "franka-sim-venv" / "bin" / "python" for c in CACHES]
    python = next((p for p in pythons if p.exists()), None)
    exe = find_franky_sim()
    if python is None or exe is None:
        return None
    venv = Path(exe).resolve().parent.parent
    models = sorted(venv.glob("lib/python*/site-packages/franky_sim/assets/fr3.xml"))
    return (str(python), models[0]) if models else None


def offline_fr3_model(franky_model: Path, out_dir: Path) -> Path:
    """franky-sim's FR3 MJCF with an absolute mesh folder, for franka-sim's ``$FR3_MJCF``
    (otherwise franka-sim downloads its model on first start and fails offline)."""
    text = franky_model.read_text()
    meshes = franky_model.parent / "meshes"
    text = re.sub(r'meshdir="[^"]*"', f'meshdir="{meshes}"', text, count=1)
    out = out_dir / "fr3.xml"
    out.write_text(text)
    return out


def _port_open(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _free_host() -> str:
    """127.0.0.1 unless a robot server already listens there (another test run), else another loopback address."""
    hosts = ["127.0.0.1"] + [f"127.0.{random.randint(1, 254)}.{random.randint(1, 254)}" for _ in range(5)]
    for h in hosts:
        if not _port_open(h, 1337) and not _port_open(h, 1338):
            return h
    raise RuntimeError("ports 1337/1338 are busy on every loopback address tried")


class SimProcess:
    """``with SimProcess(argv_of_host, log) as sim: sim.host`` - a simulator process serving on a
    loopback address, stopped by PID on exit. ``argv_of_host(host)`` builds its command line."""

    def __init__(self, argv_of_host, log_path: Path, env: dict | None = None) -> None:
        self.argv_of_host, self.log_path, self.env = argv_of_host, log_path, env
        self.proc: subprocess.Popen | None = None
        self.host = ""

    def __enter__(self) -> "SimProcess":
        self.host = _free_host()
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            self.argv_of_host(self.host), stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env={**os.environ, **(self.env or {})},
        )
        deadline = time.monotonic() + 60
        while not (_port_open(self.host, 1337) and _port_open(self.host, 1338)):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__()
                raise RuntimeError(f"the simulator did not start: {self.log_path.read_text()[-2000:]}")
            time.sleep(0.1)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.kill(self.proc.pid, 15)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, 9)
                self.proc.wait(5)
        self._log.close()


def FrankySim(exe: str, log_path: Path) -> SimProcess:  # noqa: N802 - reads like a class
    """franky-sim (MuJoCo backend) on a free loopback address."""
    return SimProcess(lambda host: [exe, "--simulator", "mujoco", "--hostname", host], log_path)


def FrankaSim(python: str, model: Path, log_path: Path) -> SimProcess:  # noqa: N802
    """franka-sim with motion limits enforced (real reflexes), offline via ``$FR3_MJCF``."""
    return SimProcess(lambda host: [python, "-c", FRANKA_SIM_SERVER, host], log_path, {"FR3_MJCF": str(model)})
