"""tkc_hwtools.demo_cmd: ``tkc demo`` records a demonstration (in the simulator, and on the hardware path
with the replay sensor and the franka robot in dry run) and parses keypoints (moved from test_commands.py)."""
from __future__ import annotations


import numpy as np
import pytest

from tkc.cli import main as tkc_main
from tkc.demo import Demonstration, read_image, write_image
from tkc.errors import InputError
from tkc_hwtools import demo_cmd

from tkc_testing import block_texture  # noqa: E402

SIM: list[str] = []  # extra overrides for the simulator (none)


texture = block_texture


@pytest.mark.slow  # end-to-end command in the simulator
def test_demo_in_the_simulator_with_automatic_keypoints(tmp_path):
    out = tmp_path / "demo"
    assert demo_cmd.main(["--out", str(out), "task=gear", "--k", "3", *SIM]) == 0
    demo = Demonstration.load(out)
    assert demo.keypoints_uv.shape == (3, 2) and demo.source == "sim" and demo.task == "gear"
    d = np.hypot(*(demo.keypoints_uv[:, None] - demo.keypoints_uv[None]).transpose(2, 0, 1))
    assert d[np.triu_indices(3, 1)].min() >= 0.3 * 240 - 1e-9
    assert demo.gripper_width_mm > 0 and demo.background is not None
    assert not np.array_equal(demo.background, demo.image)  # released frame vs grasped frame
    fig = read_image(out / "keypoints.png")
    assert fig.shape == (480, 640, 3)

def test_demo_keypoints_from_the_command_line_and_bad_input(tmp_path, capsys):
    out = tmp_path / "demo"
    assert demo_cmd.main(["--out", str(out), "--keypoints", "80,60;240,60", "task=gear", *SIM]) == 0
    assert Demonstration.load(out).keypoints_uv.tolist() == [[80.0, 60.0], [240.0, 60.0]]
    assert Demonstration.load(out).shape_calibration["source"] == "simulator"  # the gel calibration it used
    assert tkc_main(["demo", "--out", str(out), "task=gear"]) == 2
    assert "already holds a demonstration" in capsys.readouterr().err
    assert tkc_main(["demo", "--out", str(tmp_path / "d2"), "--keypoints", "80;x", "task=gear", *SIM]) == 2
    assert "--keypoints must be" in capsys.readouterr().err
    assert tkc_main(["demo", "--out", str(tmp_path / "d3"), "--keypoints", "80,60;400,60", "task=gear", *SIM]) == 2
    assert "outside the 320x240 image" in capsys.readouterr().err
    assert tkc_main(["demo", "--out", str(tmp_path / "d4"), "-m", "task=gear"]) == 2
    assert "never runs under a launcher" in capsys.readouterr().err
    assert tkc_main(["demo", "--out", str(tmp_path / "d5"), "seed=[1"]) == 2
    assert "bad config or override" in capsys.readouterr().err
    assert tkc_main(["demo"]) == 2
    assert "--out" in capsys.readouterr().err

def test_demo_on_the_hardware_path_replay_sensor_franka_dry_run(tmp_path):
    frames = tmp_path / "frames"
    write_image(frames / "000.png", texture(0))  # gripper open: the background
    write_image(frames / "001.png", texture(1))  # grasped: the goal image
    out = tmp_path / "demo"
    rc = demo_cmd.main(["--out", str(out), "--grasp-width-mm", "31.5", "--keypoints", "100,100;220,150",
                        "sensor=replay", f"sensor.source={frames}", "robot=franka", "robot.ip=null",
                        "robot.dry_run=true"])
    assert rc == 0
    demo = Demonstration.load(out)
    assert demo.source == "robot" and demo.gripper_width_mm == 31.5
    assert np.array_equal(demo.background, texture(0)) and np.array_equal(demo.image, texture(1))

def test_parse_keypoints():
    assert demo_cmd.parse_keypoints("1,2 3,4").tolist() == [[1, 2], [3, 4]]
    with pytest.raises(InputError):
        demo_cmd.parse_keypoints("1,2,3")
