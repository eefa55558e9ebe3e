"""tkc match, tkc dataset (in the simulator), tkc eval on the generated dataset."""
import csv
import json
import re

import numpy as np
import pytest

from tkc.demo import read_image, write_image
from tkc.eval.dataset import read_dataset
from tkc.testing import assert_says


def _tkc(args, capsys):
    """The CLI in-process (fast); returns (exit code, stdout, stderr)."""
    from tkc.cli import main

    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.slow  # end-to-end match
def test_match_prints_the_displacement_and_writes_figures(tmp_path, monkeypatch, capsys, texture_image):
    monkeypatch.chdir(tmp_path)
    goal = texture_image(seed=3)
    cur = np.roll(goal, shift=(0, -16), axis=(0, 1))  # object 16 px to image left
    write_image(tmp_path / "g.png", goal)
    write_image(tmp_path / "c.png", cur)
    rc, out, err = _tkc(["match", "g.png", "c.png", "--keypoints", "100,80", "220,152", "--descriptor", "ncc",
                         "--out", "fig.png"], capsys)
    assert rc == 0, err
    # content 16 px left = +16 px * 0.0634 mm/px of gripper offset to +x (the gripper must move -x)
    # (the whole-contact refinement sees np.roll's wrapped strip too: within 0.005 mm = 0.08 px)
    got = float(re.search(r"dP = \(([-+0-9.]+) mm, ", out).group(1))
    assert got == pytest.approx(1.0144, abs=0.005) and "residual 0.000 mm" in out, out
    assert read_image(tmp_path / "fig.png").shape == (502, 1280, 3)
    assert read_image(tmp_path / "fig_heatmaps.png").shape == (240, 640, 3)
    rc, out, _ = _tkc(["match", "g.png", "c.png", "-k", "100,80", "220,152", "descriptor=ncc", "--json"], capsys)
    assert json.loads(out[: out.rindex("}") + 1])["displacement"]["x_mm"] == pytest.approx(1.0144, abs=5e-3)


@pytest.mark.parametrize("args, facts", [
    (["g.png", "missing.png", "-k", "1,1", "2,2"], dict(value="missing.png", says="does not exist")),
    (["g.png", "g.png", "-k", "1,1", "900,2"], dict(says=["900", "outside"])),
    (["g.png", "g.png", "-k", "1,1", "2,2", "descriptor=nope"], dict(key="descriptor", value="nope")),
    (["g.png", "g.png", "-k", "1;1"], dict(value="1;1", says="u,v")),
])
def test_match_bad_input_is_one_line(tmp_path, monkeypatch, capsys, args, facts):
    monkeypatch.chdir(tmp_path)
    write_image(tmp_path / "g.png", np.zeros((240, 320, 3), np.uint8))
    try:
        rc, _, err = _tkc(["match", *args], capsys)
    except SystemExit as e:  # argparse's own usage error
        rc, err = e.code, capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err, err
    assert_says(err.strip().splitlines()[-1], **facts)


@pytest.mark.slow  # end-to-end dataset + eval
def test_dataset_in_the_simulator_then_eval(tmp_path, monkeypatch, capsys):
    from tkc.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["dataset", "ds", "--task", "block", "--trials", "3", "--seed", "4", "--theta-deg", "2"]) == 0
    ds = read_dataset(tmp_path / "ds")
    assert len(ds) == 3 and ds.task == "block" and ds.meta["source"] == "sim"
    t = ds.truth()
    assert (np.abs(t[:, :2]) <= 5.0 + 0.2).all() and (np.abs(t[:, 2]) <= 2.0 + 0.5).all()  # + re-grasp physics
    assert ds.meta["protocol"]["x_mm"] == [-5.0, 5.0] and ds.meta["protocol"]["trials"] == 3
    assert ds.meta["renderer"]["sensor"].startswith("tkc_sim")
    assert main(["dataset", "ds", "--task", "block", "--trials", "1"]) == 2  # never overwrites by accident
    assert "already holds a dataset" in capsys.readouterr().err
    assert main(["eval", "dataset=ds", "descriptor=ncc", "eval.figures=1", "hydra.run.dir=job"]) == 0
    s = json.loads((tmp_path / "job" / "summary.json").read_text())
    assert s["n"] == 3 and s["dataset_task"] == "block" and s["choices"]["task"] == "block"
    assert len(list(csv.DictReader((tmp_path / "job" / "predictions.csv").open()))) == 3
    assert "d_error =" in capsys.readouterr().out


def test_eval_without_a_dataset_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _tkc(["eval", "dataset=nowhere"], capsys)
    assert rc == 2 and "Traceback" not in err
    assert_says(err.strip().splitlines()[-1], value="nowhere", says="no dataset at")


def test_dataset_refuses_a_real_robot(tmp_path, monkeypatch, capsys):
    from tkc.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["dataset", "ds", "--trials", "0"]) == 2
    assert "--trials" in capsys.readouterr().err
