"""Integration test against franky-sim, a simulator speaking the real libfranka protocol.

franky-sim is installed by .ci/franky_sim.sh (its own venv); the test starts it on loopback
and stops it by PID.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tkc.types import Pose2D
from tkc_franka.robot import FrankaRobot

from .franky_sim import FrankySim, find_franky_sim

EXE = find_franky_sim()
pytestmark = pytest.mark.skipif(
    EXE is None, reason="franky-sim is not installed: run 'bash .ci/franky_sim.sh' (or set TKC_FRANKY_SIM)"
)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with FrankySim(EXE, tmp_path_factory.mktemp("franky_sim") / "sim.log") as s:
        yield s


def test_relative_moves_read_back_and_grasp_release(sim):
    r = FrankaRobot(ip=sim.host, relative_dynamics_factor=0.2, x_axis="+y", z_axis="+x",
                    max_step_mm=12.0, max_step_deg=12.0)
    with r:
        r.set_reference()
        r.move_relative(Pose2D(5.0, 0.0, 0.0))
        off = r.plane_offset()
        assert (off.x_mm, off.z_mm, off.theta_deg) == pytest.approx((5.0, 0.0, 0.0), abs=0.2)
        r.move_relative(Pose2D(-2.0, 3.0, 8.0))
        expect = Pose2D(5.0, 0.0, 0.0).compose(Pose2D(-2.0, 3.0, 8.0))
        off = r.plane_offset()
        assert off.x_mm == pytest.approx(expect.x_mm, abs=0.2)
        assert off.z_mm == pytest.approx(expect.z_mm, abs=0.2)
        assert off.theta_deg == pytest.approx(8.0, abs=0.2)
        r.release()
        assert r.gripper_width_mm() > 60.0
        r.grasp(30.0)  # franky-sim reports success for any grasp in range
        assert r.gripper_width_mm() == pytest.approx(30.0, abs=5.0)
        r.release()  # to the grasp width + release_margin_mm (10 by default, as in conf/robot/franka.yaml)
        assert r.gripper_width_mm() == pytest.approx(40.0, abs=5.0)


def test_tkc_record_drives_the_protocol_simulator_and_returns_to_the_reference(sim, tmp_path):
    """`tkc record` on the hardware path (replay sensor, franka robot) against franky-sim: truth
    from the kinematics, moves split under the step bound, the gripper back at the start."""
    import numpy as np

    from tkc.demo import Demonstration, write_image
    from tkc.eval.dataset import read_dataset
    from tkc_hwtools import record_cmd

    rng = np.random.default_rng(0)
    for i in range(2):
        write_image(tmp_path / "frames" / f"{i:03d}.png", rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    Demonstration(rng.integers(0, 255, (240, 320, 3), dtype=np.uint8), [[100, 100], [220, 150]], 30.0).save(
        tmp_path / "demo")
    probe = FrankaRobot(ip=sim.host)
    with probe:
        start = probe.ee_pose()
    rc = record_cmd.main(["--out", str(tmp_path / "ds"), "--demo", str(tmp_path / "demo"), "--trials", "2",
                          "sensor=replay", f"sensor.source={tmp_path / 'frames'}", "robot=franka",
                          f"robot.ip={sim.host}", "robot.relative_dynamics_factor=0.3", "robot.max_step_mm=4.5"])
    assert rc == 0
    t = read_dataset(tmp_path / "ds").truth()
    assert t.shape == (2, 3) and np.all(np.abs(t[:, :2]) <= 5.2) and np.abs(t[:, :2]).max() > 0.5
    assert np.all(np.abs(t[:, 2]) < 0.2)
    with probe:
        end = probe.ee_pose()
    # back at the start (the last trial was ~4.5 mm away); franky-sim's idle arm settles by up to
    # ~0.5 mm between client sessions, so this is a return check, not a precision check
    assert np.linalg.norm(end[:3, 3] - start[:3, 3]) * 1000 < 1.0


@pytest.mark.slow  # `tkc run` in a subprocess
def test_ctrl_c_during_a_move_ends_the_run_as_interrupted(sim, tmp_path):
    """A real SIGINT while the arm moves: franky preempts the motion and raises its own
    exception ("Move command preempted!"); the run still ends as a Ctrl-C does between moves
    (status interrupted, exit 130, one line), with the arm stopped short of its target."""
    import cv2
    import numpy as np

    from tkc.demo import Demonstration, write_image

    # a textured contact, seen 80 px (5.1 mm) to one side: every estimate is one confident step
    rng = np.random.default_rng(0)
    img = np.full((240, 320, 3), 128, np.uint8)
    img[60:180, 80:240] = np.clip(128 + cv2.GaussianBlur(rng.normal(0, 60, (120, 160, 3)), (0, 0), 3), 0, 255)
    Demonstration(img, [[120, 90], [200, 150], [160, 120]], 30.0).save(tmp_path / "demo")
    write_image(tmp_path / "frames" / "a.png", np.roll(img, 80, axis=1))
    probe = FrankaRobot(ip=sim.host)
    with probe:
        start = probe.ee_pose()
    run, stderr = tmp_path / "run", tmp_path / "stderr.txt"
    with stderr.open("w") as err_file:
        proc = subprocess.Popen(
            [str(Path(sys.executable).with_name("tkc")), "run", "sensor=replay", f"sensor.source={tmp_path / 'frames'}",
             "robot=franka", f"robot.ip={sim.host}", "robot.relative_dynamics_factor=0.01",
             f"task.demo={tmp_path / 'demo'}", "loop.max_iters=3", f"hydra.run.dir={run}"],
            stdout=subprocess.PIPE, stderr=err_file, text=True, env={**os.environ, "HYDRA_FULL_ERROR": "0"},
        )
    out: list[str] = []
    moving = threading.Event()

    def read() -> None:
        for line in proc.stdout:
            out.append(line)
            if "move_relative" in line:  # logged just before the move is sent
                moving.set()
        moving.set()  # the run ended without a move: the assertion below says how

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert moving.wait(120) and proc.poll() is None, "".join(out) + stderr.read_text()
        time.sleep(0.15)  # the move (5 mm at 0.01) takes about 0.5 s on franky-sim
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    reader.join(10)
    proc.stdout.close()
    stdout, err = "".join(out), stderr.read_text()
    assert rc == 130, stdout + err
    assert "Traceback" not in err and "Traceback" not in stdout
    msg = f"interrupted during iteration 1; 1 record(s) kept in {str(run)!r}"
    assert err.strip() == f"tkc: error: {msg}"
    assert "interrupted during a relative move" in stdout  # FrankaRobot stopped the arm (robot.stop(), recovery)
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["error"] == msg and s["error_type"] == "Interrupted"
    with probe:  # the arm stopped short of the 5.1 mm step, stands still and moves again
        p1 = probe.ee_pose()
        time.sleep(0.2)
        assert np.linalg.norm(probe.ee_pose()[:3, 3] - p1[:3, 3]) * 1000 < 0.05
        moved_mm = float(np.linalg.norm(p1[:3, 3] - start[:3, 3]) * 1000)
        assert moved_mm < 4.0, moved_mm  # about 0.1-0.6 mm here; the idle arm settles by up to ~0.5 mm
        probe.move_relative(Pose2D(0.5, 0.0, 0.0))
