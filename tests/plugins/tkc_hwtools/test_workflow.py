"""The documented hardware workflow (docs/hardware.md) end to end in the simulator: `tkc calibrate`
writes a sensor option, and the exact `tkc run --config-dir DIR sensor=NAME ...` line it prints
uses it (Hydra's own --config-dir, no pre-parser in the way)."""
from __future__ import annotations

import json
import re
import shlex

import pytest
from omegaconf import OmegaConf


@pytest.mark.slow
def test_calibrate_write_output_is_used_through_config_dir(tmp_path, tkc_cli):
    cal = tkc_cli(["calibrate", "task=gear", "sensor=sim", "robot=sim", "--step-deg", "0",
                   "--write", "my_conf/sensor/mini_cal.yaml"], cwd=tmp_path)
    assert cal.returncode == 0, cal.stderr
    written = tmp_path / "my_conf" / "sensor" / "mini_cal.yaml"
    assert written.is_file()
    calib = OmegaConf.to_container(OmegaConf.load(written))["calibration"]
    # the printed hint is the command a user copies: run it as printed
    hint = re.search(r"use it with: (tkc run .*) \.\.\.$", cal.stdout.strip(), flags=re.M)
    assert hint, cal.stdout
    args = shlex.split(hint.group(1))[2:]
    assert args[:2] == ["--config-dir", "my_conf"] and "sensor=mini_cal" in args

    shown = tkc_cli(["run", *args, "--cfg", "job"], cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    job = OmegaConf.to_container(OmegaConf.create(shown.stdout))
    assert job["sensor"]["calibration"]["mm_per_px"] == pytest.approx(calib["mm_per_px"])
    assert job["sensor"]["name"] == "sim"

    run = tkc_cli(["run", *args, "task=gear", "seed=0", "hydra.run.dir=out"], cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["choices"]["sensor"] == "mini_cal" and s["iterations"] >= 1
    used = OmegaConf.to_container(OmegaConf.load(tmp_path / "out" / "config.yaml"))["sensor"]["calibration"]
    assert used["center_px"] == pytest.approx(calib["center_px"])


def test_hydra_flags_reach_hydra(tmp_path, tkc_cli):
    d = tmp_path / "mine" / "sensor"
    d.mkdir(parents=True)
    (d / "sim_noisy.yaml").write_text("defaults:\n  - sim\n  - _self_\nnoise_std: 3.5\n")
    p = tkc_cli(["run", "--config-dir", str(tmp_path / "mine"), "sensor=sim_noisy", "--cfg", "job"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert OmegaConf.create(p.stdout).sensor.noise_std == 3.5
    info = tkc_cli(["run", "--info", "searchpath"], cwd=tmp_path)
    assert info.returncode == 0 and "pkg://tkc.conf" in info.stdout, info.stderr
    h = tkc_cli(["run", "--help"], cwd=tmp_path)
    assert h.returncode == 0 and "descriptor: " in h.stdout and "sensor: " in h.stdout
    bad = tkc_cli(["run", "seed=[1"], cwd=tmp_path)
    assert bad.returncode == 2 and "seed=[1" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    (tmp_path / "mine" / "short.yaml").write_text("defaults:\n  - config\n  - _self_\nseed: 41\n")
    n = tkc_cli(["run", "--config-dir", str(tmp_path / "mine"), "--config-name", "short", "--cfg", "job"], cwd=tmp_path)
    assert n.returncode == 0 and OmegaConf.create(n.stdout).seed == 41, n.stderr
