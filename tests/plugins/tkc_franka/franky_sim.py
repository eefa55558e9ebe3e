"""Start and stop a franky-sim process (the libfranka network protocol on loopback) by PID."""
from __future__ import annotations

import os
import random
import shutil
import socket
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
CANDIDATES = [
    REPO / ".ci-cache" / "franky-sim-venv" / "bin" / "franky-sim",
    Path("/tmp/tkc-franky-sim-venv/bin/franky-sim"),
]


def find_franky_sim() -> str | None:
    """$TKC_FRANKY_SIM, then franky-sim on PATH, then the venvs .ci/franky_sim.sh creates."""
    env = os.environ.get("TKC_FRANKY_SIM")
    if env:
        return env if Path(env).exists() else None
    found = shutil.which("franky-sim")
    if found:
        return found
    return next((str(p) for p in CANDIDATES if p.exists()), None)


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


class FrankySim:
    """``with FrankySim(exe) as sim: sim.host`` - a running simulator, stopped by PID on exit."""

    def __init__(self, exe: str, log_path: Path) -> None:
        self.exe, self.log_path = exe, log_path
        self.proc: subprocess.Popen | None = None
        self.host = ""

    def __enter__(self) -> "FrankySim":
        self.host = _free_host()
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            [self.exe, "--simulator", "mujoco", "--hostname", self.host],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 60
        while not (_port_open(self.host, 1337) and _port_open(self.host, 1338)):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__()
                raise RuntimeError(f"franky-sim did not start: {self.log_path.read_text()[-2000:]}")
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
