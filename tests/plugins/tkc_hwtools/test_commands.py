"""`tkc demo`, `tkc calibrate` and `tkc record` as a user runs them: in the simulator, and on the
hardware code path with the replay sensor and the franka robot in dry run."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from tkc.cli import main as tkc_main
from tkc.demo import Demonstration, read_image, write_image
from tkc.errors import ConfigError, InputError
from tkc.eval.dataset import read_dataset
from tkc.types import Pose2D
from tkc_hwtools import calibrate_cmd, demo_cmd, record_cmd
from tkc_hwtools.config import compose_config

SIM: list[str] = []  # extra overrides for the simulator (none)


def texture(seed: int, h: int = 240, w: int = 320) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (h // 8, w // 8, 3)).astype(np.uint8)
    return np.ascontiguousarray(np.kron(small, np.ones((8, 8, 1), np.uint8)))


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


@pytest.mark.slow  # end-to-end command in the simulator
def test_calibrate_recovers_a_rotated_anisotropic_mounting_in_the_simulator(tmp_path, capsys):
    yaml_path = tmp_path / "conf" / "sensor" / "sim_cal.yaml"
    truth = ["sensor.calibration.axes=[[0,1],[1,0]]", "sensor.calibration.mm_per_px=[0.07,0.06]",
             "sensor.calibration.center_px=[150,125]"]
    rc = calibrate_cmd.main(["task=gear", "correspondence.refine=ncc", "robot.regrasp_noise={x_mm:0,z_mm:0,theta_deg:0}",
                             *truth, *SIM, "--write", str(yaml_path)])
    assert rc == 0
    assert "residual RMS" in capsys.readouterr().out
    cal = OmegaConf.to_container(OmegaConf.load(yaml_path))["calibration"]
    assert cal["axes"] == [[0.0, 1.0], [1.0, 0.0]]
    assert cal["mm_per_px"] == pytest.approx([0.07, 0.06], rel=0.03)
    assert cal["center_px"] == pytest.approx([150, 125], abs=15)  # from +-5 deg rotations: ~10 px
    report = json.loads(yaml_path.with_suffix(".report.json").read_text())
    assert report["rms_px"] < 1.5 and len(report["moves"]) == 6
    # the written file is a sensor option: tkc run --config-dir DIR sensor=sim_cal
    cfg = compose_config(["sensor=sim_cal"], config_dir=str(tmp_path / "conf"))
    assert cfg["sensor"]["name"] == "sim" and cfg["sensor"]["calibration"]["axes"] == [[0.0, 1.0], [1.0, 0.0]]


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


def test_parse_keypoints():
    assert demo_cmd.parse_keypoints("1,2 3,4").tolist() == [[1, 2], [3, 4]]
    with pytest.raises(InputError):
        demo_cmd.parse_keypoints("1,2,3")
