"""Sweep tables: aggregation over seeds, the SweepTable callback, tkc report, and the refusal of
hardware under a multi-process launcher."""
import csv
import json
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tkc.errors import ConfigError
from tkc.interfaces import Robot
from tkc.sweep import SweepTable, collect
from tkc.types import Pose2D
from tkc.testing import assert_says


def _job(root: Path, num: int, task: str, seed: int, **metrics) -> None:
    d = root / str(num)
    d.mkdir(parents=True)
    s = {"choices": {"task": task, "descriptor": "sift", "correspondence": "argmax", "solver": "rigid",
                     "sensor": "sim", "robot": "sim"},
         "overrides": [f"task={task}", f"seed={seed}"], "status": "converged", **metrics}
    (d / "summary.json").write_text(json.dumps(s))


def _fake_sweep(root: Path) -> Path:
    _job(root, 0, "gear", 0, success=True, converged=True, iterations=2, final_error_mm=0.1, final_error_deg=0.2)
    _job(root, 1, "gear", 1, success=False, converged=True, iterations=4, final_error_mm=0.7, final_error_deg=0.4)
    _job(root, 2, "block", 0, success=True, converged=True, iterations=3, final_error_mm=0.2, final_error_deg=0.0)
    _job(root, 3, "block", 1, status="error", success=False, iterations=1, error="boom")
    return root


def test_callback_aggregates_each_configuration_over_seeds(tmp_path, capsys):
    sweep = _fake_sweep(tmp_path / "sweep")
    with pytest.raises(SystemExit) as ended:  # a job failed: the sweep's exit code, after the table
        SweepTable().on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}}}))
    assert ended.value.code == 1
    rows = list(csv.DictReader((sweep / "table.csv").open()))
    assert [r["task"] for r in rows] == ["gear", "block"]
    gear, block = rows
    assert gear["n_seeds"] == "2" and float(gear["success_rate"]) == pytest.approx(0.5)
    assert float(gear["success_std"]) == pytest.approx(0.5)
    assert float(gear["iterations_mean"]) == pytest.approx(3.0) and float(gear["iterations_std"]) == pytest.approx(1.0)
    assert float(gear["final_error_mm_mean"]) == pytest.approx(0.4)
    assert float(gear["final_error_mm_std"]) == pytest.approx(0.3)
    assert block["errors"] == "1" and float(block["success_rate"]) == pytest.approx(0.5)
    assert float(block["final_error_mm_mean"]) == pytest.approx(0.2)  # the failed seed has no final error
    assert len(list(csv.DictReader((sweep / "results.csv").open()))) == 4
    md = (sweep / "table.md").read_text()
    assert "| gear | sift | argmax | rigid | 2 | 0.500 |" in md
    assert (sweep / "errors.png").stat().st_size > 1000
    assert "2 configurations from 4 jobs" in capsys.readouterr().out
    assert [r["seed"] for r in collect(sweep)] == ["0", "1", "0", "1"]


def test_report_merges_sweep_folders(tmp_path, capsys):
    from tkc.cli import main

    a = _fake_sweep(tmp_path / "a")
    b = tmp_path / "b"
    _job(b, 0, "gear", 2, success=True, converged=True, iterations=1, final_error_mm=0.1, final_error_deg=0.0)
    assert main(["report", str(a), str(b), "--out", str(tmp_path / "merged")]) == 0
    rows = list(csv.DictReader((tmp_path / "merged" / "table.csv").open()))
    gear = next(r for r in rows if r["task"] == "gear")
    assert gear["n_seeds"] == "3" and float(gear["success_rate"]) == pytest.approx(2 / 3)
    assert "| gear |" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "nothing-here")]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2


@pytest.mark.slow  # closed-loop sweep
def test_closed_loop_sweep_in_the_simulator(tmp_path, monkeypatch, capsys):
    from tkc.cli import main

    monkeypatch.chdir(tmp_path)
    rc = main(["run", "-m", "task=gear", "seed=0,1", "loop.max_iters=1", "descriptor=ncc",
               "robot.initial_offset={x_mm:1.0,z_mm:1.0,theta_deg:0.0}", f"hydra.sweep.dir={tmp_path / 's'}"])
    assert rc in (0, 1), capsys.readouterr().err  # 1 = a job stopped with an error; it still has a row
    rows = list(csv.DictReader((tmp_path / "s" / "table.csv").open()))
    assert len(rows) == 1 and rows[0]["n_seeds"] == "2"
    finals = [json.loads((tmp_path / "s" / str(i) / "summary.json").read_text()).get("final_error_mm") for i in (0, 1)]
    finals = [f for f in finals if isinstance(f, (int, float))]
    if finals:
        assert float(rows[0]["final_error_mm_mean"]) == pytest.approx(sum(finals) / len(finals), abs=1e-4)
    run0 = tmp_path / "s" / "0"
    assert (run0 / "matches" / "iter_000.png").is_file()
    assert (run0 / "heatmaps" / "iter_000.png").is_file()  # argmax gives heatmaps: every run folder has them


class _Arm(Robot):
    """A stand-in for a real arm at the hardware boundary; records whether it was ever connected."""

    is_hardware = True

    def __init__(self):
        self.connected = False

    def connect(self):
        self.connected = True

    def grasp(self, width_mm):
        raise AssertionError("must not move")

    def release(self):
        raise AssertionError("must not move")

    def move_relative(self, command: Pose2D):
        raise AssertionError("must not move")


def test_hardware_is_refused_under_a_parallel_launcher(tmp_path, monkeypatch):
    from tkc import app, loop
    from tkc_testing import compose

    arm = _Arm()
    real = app.build_rig

    def rig(cfg, context):
        sensor, _ = real(cfg, context)
        arm.name = "franka"
        return sensor, arm

    monkeypatch.setattr(app, "build_rig", rig)
    cfg = compose(["task=gear"])
    with pytest.raises(ConfigError) as e:
        loop.run(cfg, tmp_path / "run", extra={"parallel_launcher": "hydra_plugins.x.JoblibLauncher"})
    assert_says(e, value="franka", says=["parallel launcher", "JoblibLauncher"])
    assert not arm.connected
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "error" and s["error_type"] == "ConfigError"


def test_sweep_size_counts_the_jobs_of_a_basic_sweep():
    from tkc.sweep import sweep_size

    assert sweep_size(["task=gear,block", "seed=0,1,2", "loop.tau_mm=0.1"]) == 6
    assert sweep_size(["seed=range(5)"]) == 5
    assert sweep_size([]) == 1
