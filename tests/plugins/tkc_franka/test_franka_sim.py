"""The error paths against franka-sim, a libfranka-protocol simulator that raises real reflexes
(motion limits enforced) and reports a grasp of nothing as failed. Runs offline on franky-sim's
FR3 model; installed by .ci/franky_sim.sh."""
import pytest

from tkc.errors import HardwareError
from tkc.types import Pose2D
from tkc_franka.robot import FrankaRobot

from .franky_sim import FrankaSim, find_franka_sim, offline_fr3_model

FOUND = find_franka_sim()
pytestmark = pytest.mark.skipif(
    FOUND is None,
    reason="franka-sim (and franky-sim, whose FR3 model it uses offline) is not installed: run 'bash .ci/franky_sim.sh'",
)


def test_a_reflex_ends_the_move_cleanly_and_the_arm_is_usable_after_recovery(tmp_path):
    python, franky_model = FOUND
    model = offline_fr3_model(franky_model, tmp_path)
    with FrankaSim(python, model, tmp_path / "sim.log") as sim:
        # rotate about the flange axis towards joint 7's limit: the FCI's joint velocity limit
        # shrinks near a position limit, so a reflex must come within 210 deg
        r = FrankaRobot(ip=sim.host, x_axis="+x", z_axis="+y", relative_dynamics_factor=0.2,
                        max_step_deg=30.0, max_total_deg=400.0)
        with r:
            r.set_reference()
            error = None
            for _ in range(8):
                try:
                    r.move_relative(Pose2D(0.0, 0.0, 30.0))
                except HardwareError as e:
                    error = str(e)
                    break
            assert error is not None, "no reflex within 240 deg of joint 7"
            assert "reflex" in error and "stopped and its error cleared" in error and "\n" not in error
            reached = r.plane_offset().theta_deg
            # recovered: the arm moves again. On a loaded 2-core machine the simulator can fall
            # behind real time and raise a velocity-discontinuity reflex on the first move after
            # recovery, so the arm gets a second chance (each failure is itself stopped + cleared)
            for attempt in range(2):
                try:
                    r.move_relative(Pose2D(0.0, 0.0, -10.0))
                    break
                except HardwareError as e:
                    assert "discontinuity" in str(e) and attempt == 0, e
                    reached = r.plane_offset().theta_deg
            assert r.plane_offset().theta_deg == pytest.approx(reached - 10.0, abs=1.0)
            with pytest.raises(HardwareError, match="did not grasp the object at 30.0 mm"):
                r.grasp(30.0)  # nothing between the fingers
