"""Integration test against franky-sim, a simulator speaking the real libfranka protocol.

franky-sim is installed by .ci/franky_sim.sh (its own venv); the test starts it on loopback
and stops it by PID.
"""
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
        r.release()
        assert r.gripper_width_mm() > 60.0
