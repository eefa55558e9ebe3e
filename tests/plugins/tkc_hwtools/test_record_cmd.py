"""tkc_hwtools.record_cmd: ``tkc record`` writes an evaluation dataset (in the simulator, and on the hardware
path), its truth, its refusals and its split moves (moved from test_commands.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tkc.demo import Demonstration, write_image
from tkc.errors import ConfigError
from tkc.eval.dataset import read_dataset
from tkc.types import Pose2D
from tkc_hwtools import record_cmd

from tkc_testing import block_texture  # noqa: E402

SIM: list[str] = []  # extra overrides for the simulator (none)


texture = block_texture


@pytest.mark.slow  # end-to-end command in the simulator
def test_record_in_the_simulator_writes_the_evaluation_format(tmp_path):
    out = tmp_path / "ds"
    assert record_cmd.main(["--out", str(out), "--trials", "3", "task=gear", *SIM]) == 0
    ds = read_dataset(out)
    assert len(ds) == 3 and ds.meta["source"] == "sim" and ds.task == "gear"
    t = ds.truth()
    assert np.all(np.abs(t[:, :2]) <= 5.5) and np.all(np.abs(t[:, 2]) < 1.5)
    assert len({tuple(r) for r in np.round(t, 3)}) == 3
    assert ds.image(0).shape == ds.demo.image.shape

def test_record_on_the_hardware_path_takes_truth_from_kinematics(tmp_path):
    frames = tmp_path / "frames"
    for i in range(3):
        write_image(frames / f"{i:03d}.png", texture(i))
    Demonstration(texture(9), [[100, 100], [220, 150]], 30.0).save(tmp_path / "demo")
    out = tmp_path / "ds"
    rc = record_cmd.main(["--out", str(out), "--demo", str(tmp_path / "demo"), "--trials", "4", "--range-mm", "5",
                          "sensor=replay", f"sensor.source={frames}", "robot=franka", "robot.ip=null",
                          "robot.dry_run=true", "robot.max_step_mm=4.5"])
    assert rc == 0
    ds = read_dataset(out)
    assert ds.meta["source"] == "robot" and len(ds) == 4
    t = ds.truth()
    assert np.all(np.abs(t[:, :2]) <= 5.0 + 1e-6) and np.allclose(t[:, 2], 0.0, atol=1e-9)
    assert np.abs(t[:, :2]).max() > 1.0  # really random offsets

def test_record_with_a_replay_sensor_and_the_simulated_robot_has_no_simulator_truth(tmp_path, capsys):
    """Before: the simulator's true offsets and ``"source": "sim"`` for replayed frames it never rendered."""
    frames = tmp_path / "frames"
    for i in range(3):
        write_image(frames / f"{i:03d}.png", texture(i))
    Demonstration(texture(9), [[100, 100], [220, 150]], 30.0).save(tmp_path / "demo")
    out = tmp_path / "ds"
    rc = record_cmd.main(["--out", str(out), "--demo", str(tmp_path / "demo"), "--trials", "3",
                          "sensor=replay", f"sensor.source={frames}", "robot=sim"])
    assert rc == 0
    ds = read_dataset(out)
    assert ds.meta["source"] == "robot" and len(ds) == 3  # what produced the images: not the simulator
    lines = [s for s in capsys.readouterr().out.splitlines() if s.startswith("trial ")]
    assert len(lines) == 3 and all(s.endswith("from the commanded") for s in lines)

def test_record_refuses_a_real_robot_without_a_demonstration(tmp_path):
    frames = tmp_path / "frames"
    write_image(frames / "000.png", texture(0))
    with pytest.raises(ConfigError, match="needs a demonstration"):
        record_cmd.main(["--out", str(tmp_path / "ds"), "sensor=replay", f"sensor.source={frames}", "robot=franka",
                         "robot.ip=null", "robot.dry_run=true"])

@pytest.mark.parametrize("p,n", [(Pose2D(9.0, -3.0, 0.0), 3), (Pose2D(4.0, 2.0, 12.0), 4), (Pose2D(1, 1, -30), 2)])
def test_split_moves_compose_back_to_the_whole(p, n):
    part = record_cmd.pose_root(p, n)
    acc = Pose2D()
    for _ in range(n):
        acc = acc.compose(part)
    assert (acc.x_mm, acc.z_mm, acc.theta_deg) == pytest.approx((p.x_mm, p.z_mm, p.theta_deg), abs=1e-9)
    assert part.norm_mm <= p.norm_mm / n * (1 + math.radians(abs(p.theta_deg))) + 1e-9
