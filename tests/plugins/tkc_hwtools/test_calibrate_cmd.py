"""tkc_hwtools.calibrate_cmd: ``tkc calibrate`` recovers the sensor's mounting in the simulator
(moved from test_commands.py)."""
from __future__ import annotations

import json

import pytest
from omegaconf import OmegaConf

from tkc_hwtools import calibrate_cmd
from tkc_hwtools.config import compose_config

SIM: list[str] = []  # extra overrides for the simulator (none)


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
