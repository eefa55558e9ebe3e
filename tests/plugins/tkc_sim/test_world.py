"""Re-grasp physics: error, slip, press depth and width per grasp; the true offset."""
from __future__ import annotations

import numpy as np
import pytest

from tkc.errors import ConfigError, HardwareError
from tkc.types import Pose2D


def test_regrasp_error_is_gaussian_with_the_configured_std(rig):
    s, r = rig(robot={"regrasp_noise": {"x_mm": 0.1, "z_mm": 0.2, "theta_deg": 0.5}})
    r.go_to_demonstration()
    assert r.true_offset() == Pose2D()
    errs = []
    for _ in range(400):
        r.release()
        before = r.true_offset()
        r.grasp(0.0)
        errs.append(before.inverse().compose(r.true_offset()).as_dict())
    e = np.array([[d["x_mm"], d["z_mm"], d["theta_deg"]] for d in errs])
    assert np.abs(e.mean(0)).max() < 0.05
    assert e.std(0) == pytest.approx([0.1, 0.2, 0.5], rel=0.15)


def test_shift_then_regrasp_changes_the_offset_by_the_command(rig):
    s, r = rig(robot={"regrasp_noise": {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}})
    r.start_trial()
    start = r.true_offset()
    r.release()
    cmd = start.inverse()
    r.move_relative(cmd)
    r.grasp(0.0)
    assert r.true_offset().norm_mm < 1e-9 and abs(r.true_offset().theta_deg) < 1e-9
    with pytest.raises(HardwareError, match="release first"):
        r.move_relative(Pose2D(1.0, 0.0, 0.0))


def test_slip_on_closing_moves_the_object_down(rig):
    s, r = rig(robot={"regrasp_noise": {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0},
                      "slip": {"probability": 1.0, "mean_mm": 0.3, "std_mm": 0.05}})
    r.go_to_demonstration()
    assert r.true_offset() == Pose2D()  # the demonstration itself is exact
    r.release()
    r.grasp(0.0)
    off = r.true_offset()
    assert off.z_mm == pytest.approx(0.3, abs=0.2) and off.z_mm > 0 and off.x_mm == pytest.approx(0.0)
    with pytest.raises(ConfigError, match="slip"):
        rig(robot={"slip": {"probability": 2.0}})


def test_press_depth_and_width_vary_per_grasp(rig):
    s, r = rig({"kind": "block", "thickness_mm": 12.0},
               robot={"press_depth_mm": [0.4, 0.6], "width_mm": None, "width_std_mm": 0.05})
    depths, widths = [], []
    for _ in range(50):
        r.release()
        r.grasp(0.0)
        depths.append(s.world.press_depth_mm)
        widths.append(r.gripper_width_mm())
    assert 0.4 <= min(depths) < max(depths) <= 0.6 and np.std(depths) > 0.03
    assert np.mean(widths) == pytest.approx(12.0, abs=0.03) and 0.02 < np.std(widths) < 0.1
    # a deeper press gives a wider contact
    r.release(); r.grasp(0.0)
    s.world.press_depth_mm = 0.4
    shallow = float(s.world.indentation_mm().sum())
    s.world.press_depth_mm = 0.6
    assert float(s.world.indentation_mm().sum()) > shallow


def test_start_offsets_are_uniform_in_the_configured_ranges(rig):
    s, r = rig(robot={"initial_offset": {"x_mm": 5.0, "z_mm": 5.0, "theta_deg": 0.0}})
    offs = []
    for _ in range(300):
        r.start_trial()
        o = r.true_offset()
        offs.append((o.x_mm, o.z_mm, o.theta_deg))
    o = np.array(offs)
    assert np.abs(o[:, :2]).max() <= 5.0 and np.abs(o[:, 2]).max() == 0.0
    assert o[:, :2].std(0) == pytest.approx(10 / np.sqrt(12), rel=0.15)  # uniform on [-5, 5]


def test_new_capture_state_per_grasp(rig):
    s, r = rig()
    r.go_to_demonstration()
    a, b = s.capture().astype(float), s.capture().astype(float)
    r.release(); r.grasp(0.0)
    c = s.capture().astype(float)
    # same grasp: only frame noise; a new grasp: also the offset pattern and gain (and the re-grasp error)
    assert np.abs(a - b).mean() < np.abs(a - c).mean()


def test_released_gripper_sees_nothing(rig):
    s, r = rig()
    r.release()
    assert float(s.world.indentation_mm().abs().max()) == 0.0
