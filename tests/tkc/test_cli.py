"""`tkc` as a user runs it: a single run, a multirun, `tkc plugins`, and every bad input."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from tkc.demo import Demonstration
from tkc.testing import assert_says


def test_single_run_writes_the_run_folder(tmp_path, tkc_cli):
    p = tkc_cli(["run", "task=gear", "seed=0", "hydra.run.dir=out"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "iter 0: dP = (" in p.stdout and "result: converged" in p.stdout
    out = tmp_path / "out"
    for f in ["config.yaml", "demo/demo.json", "demo/goal.png", "iterations.jsonl", "summary.json",
              "images/iter_000.png", "matches/iter_000.png", ".hydra/config.yaml"]:
        assert (out / f).is_file(), f
    s = json.loads((out / "summary.json").read_text())
    assert s["choices"]["task"] == "gear" and s["success"] is True
    assert len((out / "iterations.jsonl").read_text().splitlines()) == s["iterations"]


def test_multirun_writes_one_table(tmp_path, tkc_cli):
    p = tkc_cli(["run", "-m", "task=gear,block", "seed=0,1", "hydra.sweep.dir=sweep"], cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((tmp_path / "sweep" / "results.csv").open()))
    assert len(rows) == 4
    assert sorted((r["task"], r["overrides"]) for r in rows) == sorted(
        (t, f"task={t} seed={s}") for t in ("gear", "block") for s in (0, 1))
    assert all(r["descriptor"] == "contact" and r["status"] for r in rows)
    for i in range(4):
        assert (tmp_path / "sweep" / str(i) / "summary.json").is_file()


def test_plugins_lists_kinds_dists_and_options(tmp_path, tkc_cli):
    p = tkc_cli(["plugins", "--check"], cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    for kind, name in [("descriptor", "sift"), ("correspondence", "argmax"), ("solver", "two_point"),
                       ("solver", "rigid"), ("sensor", "sim"), ("robot", "sim")]:
        assert f"{kind}={name}" in p.stdout
    assert "from tkc-tactile 0.1.0" in p.stdout


def _demo(tmp_path, size=(240, 320)):
    img = np.full((*size, 3), 128, np.uint8)
    Demonstration(img, [[30, 30], [100, 80]], 20.0).save(tmp_path / "demo")
    return tmp_path / "demo"


BAD = [  # the facts each sentence states (tkc.testing.assert_says): the key, the value, what is allowed, the source
    (["descriptor.name=nope"], dict(key="descriptor", value="nope", says=["unknown descriptor", "available descriptors: ", "sift"])),
    (["descriptor=nope"], dict(key="descriptor", value="nope", says=["is not an option of 'descriptor'", "the options are ", "sift"])),
    (["task.demo=/does/not/exist"], dict(value="/does/not/exist", says=["no demonstration at", "demo.json"])),
    (["task.keypoints_uv=[[10,10],[400,10]]"], dict(key="task.keypoints_uv", value=[[400.0, 10.0]],
                                                    says=["lie outside the 320x240 image", "u must be in [0, 319]"])),
    (["solver=two_point", "task.keypoints_uv=[[79,61],[240,61],[160,100]]"],
     dict(says=["two_point needs exactly 2 keypoints", "has 3", "solver=rigid"])),
    (["descriptor.stride=abc"], dict(key="descriptor.stride", value="abc", allowed="an integer in [1, 64]",
                                     source="the override descriptor.stride=abc")),
    (["seed=[1"], dict(value="seed=[1", says="as an override; write key=value")),
    (["seed=abc"], dict(key="seed", value="abc", allowed="an integer", source="the override seed=abc")),
    (["sensor.calibration.axes=[[2,0],[0,1]]"], dict(key="sensor.calibration.axes", value=[[2, 0], [0, 1]],
                                                     allowed="a 2x2 orthonormal matrix",
                                                     source="the override sensor.calibration.axes=[[2,0],[0,1]]")),
    (["safety.max_step_mm=0.5"], dict(key="safety.max_step_mm", value=0.5, says="refusing a step of 3.27 mm")),
]


@pytest.mark.parametrize("overrides,facts", BAD)
def test_bad_input_gives_one_clear_message(tmp_path, tkc_cli, overrides, facts):
    p = tkc_cli(["run", "task=gear", "hydra.run.dir=out", *overrides], cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("tkc: error: "), p.stderr
    assert_says(last, **facts)
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout


def test_image_size_different_from_demo(tmp_path, tkc_cli):
    demo = _demo(tmp_path, size=(120, 160))
    p = tkc_cli(["run", "task=gear", f"task.demo={demo}", "hydra.run.dir=out"], cwd=tmp_path)
    assert p.returncode == 2
    # refused before anything moves: the demonstration's geometry is not the sensor's (docs/sensors.md)
    err = p.stderr.strip().splitlines()[-1]
    assert err.startswith("tkc: error: the demonstration ") and "Traceback" not in p.stderr, err
    assert_says(err, value=str(demo), says=["was recorded at 160x120 px", "configured at 320x240 px",
                                            "another sensor's geometry", "sensor.calibration"])


def test_unknown_command(tmp_path, tkc_cli):
    p = tkc_cli(["frobnicate"], cwd=tmp_path)
    assert p.returncode == 2
    assert_says(p.stderr.strip().splitlines()[-1], value="frobnicate", says="unknown command")


def test_loaded_demo_keeps_its_keypoints_unless_replaced(tmp_path, tkc_cli):
    demo = _demo(tmp_path, size=(240, 320))
    p = tkc_cli(["run", "task=gear", f"task.demo={demo}", "+task.demo_keypoints_uv=[[10,10],[400,10]]",
                 "hydra.run.dir=out"], cwd=tmp_path)
    assert p.returncode == 2
    assert_says(p.stderr.strip().splitlines()[-1], key="task.demo_keypoints_uv", value=[[400.0, 10.0]],
                says="lie outside the 320x240 image")


@pytest.mark.slow
def test_in_process_sweep_with_a_failed_job_exits_1_after_its_table(tmp_path, tkc_cli):
    # no module global carries the failure: the sweep callback reads the jobs' summaries back
    p = tkc_cli(["run", "-m", "task=block", "loop.max_iters=1", "descriptor.stride=4,abc", "hydra.sweep.dir=sweep"],
                cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert "1 job(s) of the sweep failed: 1: " in p.stderr and "Traceback" not in p.stderr
    assert (tmp_path / "sweep" / "results.csv").is_file()
    rows = list(csv.DictReader((tmp_path / "sweep" / "results.csv").open()))
    assert len(rows) == 2


def test_tkc_plugins_shows_the_values_an_option_yaml_gives_not_only_constructor_defaults():
    from tkc.cli import options_line, presets_of

    line = options_line("descriptor", "sift", {"sift": {"name": "sift", "stride": 8}})
    assert "stride=8 (default 4) (in [1, 64])" in line and "bin_size=6 (in [1, 32])" in line
    yamls = {"dino_vits16": {"name": "dino", "model": "vits16", "defaults": ["/tkc_defaults/descriptor/dino@_here_"]}}
    from tkc.config import option_values

    values = option_values("descriptor", "dino_vits16", yamls)  # a preset: its values over the dino plugin's defaults
    assert values["name"] == "dino" and values["model"] == "vits16" and values["layer"] == 9
    assert presets_of("descriptor", "dino", yamls) == ["descriptor=dino_vits16 model=vits16"]
    assert "model=vits8 " in options_line("descriptor", "dino")  # the plugin's own option: no YAML, the defaults


def test_the_callers_sys_argv_is_restored_after_hydra_read_it(tmp_path, monkeypatch, capsys):
    """Hydra 1.3's ``@hydra.main`` reads ``sys.argv`` (docs/architecture.md): ``tkc run`` swaps it in
    one place and gives it back, also when the job fails."""
    import sys

    from tkc.cli import main

    mine = ["my_script.py", "--my-flag"]
    monkeypatch.setattr(sys, "argv", mine)
    assert main(["run", "loop.tau_mm=-1", f"hydra.run.dir={tmp_path / 'r'}"]) == 2
    assert sys.argv is mine and sys.argv == ["my_script.py", "--my-flag"]
    assert_says(capsys.readouterr().err.strip().splitlines()[-1], key="loop.tau_mm", value=-1,
                source="the override loop.tau_mm=-1")
