"""``tkc shape calibrate`` and ``tkc shape reconstruct`` as a user runs them (in-process through
:func:`tkc.cli.main`: exit codes, outputs, one-sentence errors)."""
from __future__ import annotations

import json

import numpy as np
from shape_testing import CALIBRATION, presses

from tkc.cli import main
from tkc.demo import write_image


def _files(tmp_path):
    bg, cal, held = presses()
    write_image(tmp_path / "bg.png", bg)
    names = []
    for i, (p, (d, _, _)) in enumerate(zip(cal, CALIBRATION)):
        write_image(tmp_path / f"p{i}.png", p.image)
        names.append(f"{tmp_path / f'p{i}.png'}@{d:g}")
    write_image(tmp_path / "frame.png", held[0].image)
    return names


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tkc: error: "), err
    return err[0]


def test_calibrate_then_reconstruct(tmp_path, capsys):
    names = _files(tmp_path)
    assert main(["shape", "calibrate", "--mm-per-px", "0.0634", "--background", str(tmp_path / "bg.png"), *names,
                 "--out", str(tmp_path / "gel.json"), "--balance"]) == 0
    out = capsys.readouterr().out
    assert "used 6 of 6 presses" in out and (tmp_path / "gel.circles.png").is_file()
    written = json.loads((tmp_path / "gel.json").read_text())
    assert written["image_size"] == [240, 320] and written["fit"]["balanced"] is True
    assert main(["shape", "reconstruct", str(tmp_path / "frame.png"), "--background", str(tmp_path / "bg.png"),
                 "--calibration", str(tmp_path / "gel.json"), "--out", str(tmp_path / "h.npy"),
                 "--normals", str(tmp_path / "n.npy"), "--picture", str(tmp_path / "h.png")]) == 0
    assert "press depth 0.7" in capsys.readouterr().out
    h, n = np.load(tmp_path / "h.npy"), np.load(tmp_path / "n.npy")
    assert h.shape == (240, 320) and h.dtype == np.float32 and n.shape == (240, 320, 3)
    assert (tmp_path / "h.png").is_file()


def test_calibrate_with_the_height_gain_prints_and_stores_it(tmp_path, capsys):
    names = _files(tmp_path)
    assert main(["shape", "calibrate", "--mm-per-px", "0.0634", "--background", str(tmp_path / "bg.png"), *names,
                 "--out", str(tmp_path / "gel.json"), "--height-gain"]) == 0
    written = json.loads((tmp_path / "gel.json").read_text())
    gain = written["height_gain"]
    assert gain != 1.0 and written["fit"]["height_gain"] == round(gain, 4)
    assert f"height gain {gain:.3f} from {written['fit']['height_gain_presses']} presses wholly in view" in capsys.readouterr().out


def test_a_press_without_ball_diameter_is_one_sentence(tmp_path, capsys):
    _files(tmp_path)
    assert main(["shape", "calibrate", "--mm-per-px", "0.0634", "--background", str(tmp_path / "bg.png"),
                 str(tmp_path / "p0.png"), "--out", str(tmp_path / "gel.json")]) == 2
    assert "has no ball diameter; give --ball-mm D or write it PATH@D" in _error_line(capsys)


def test_no_usable_press_is_one_sentence(tmp_path, capsys):
    _files(tmp_path)
    assert main(["shape", "calibrate", "--ball-mm", "6", "--mm-per-px", "0.0634", "--background",
                 str(tmp_path / "bg.png"), str(tmp_path / "bg.png"), "--out", str(tmp_path / "gel.json")]) == 2
    assert "no usable ball press: bg.png shows no contact" in _error_line(capsys)
    assert not (tmp_path / "gel.json").exists()


def test_a_corrupt_calibration_is_one_sentence(tmp_path, capsys):
    _files(tmp_path)
    (tmp_path / "gel.json").write_text("garbage")
    assert main(["shape", "reconstruct", str(tmp_path / "frame.png"), "--background", str(tmp_path / "bg.png"),
                 "--calibration", str(tmp_path / "gel.json"), "--out", str(tmp_path / "h.npy")]) == 2
    assert "is not valid JSON" in _error_line(capsys)


def test_bad_arguments_are_one_sentence(capsys):
    assert main(["shape", "calibrate", "--mm-per-px", "-1", "--background", "x.png", "a.png", "--out", "g.json"]) == 2
    assert "--mm-per-px '-1' must be one positive number" in _error_line(capsys)
    assert main(["shape", "rebuild"]) == 2
    assert "unknown subcommand 'rebuild'" in _error_line(capsys)


def test_calibrate_with_the_lookup_table_then_reconstruct(tmp_path, capsys):
    names = _files(tmp_path)
    assert main(["shape", "calibrate", "--mm-per-px", "0.0634", "--background", str(tmp_path / "bg.png"), *names,
                 "--out", str(tmp_path / "gel.json"), "--model", "lut"]) == 0
    assert json.loads((tmp_path / "gel.json").read_text())["model"]["kind"] == "lut"
    capsys.readouterr()
    assert main(["shape", "reconstruct", str(tmp_path / "frame.png"), "--background", str(tmp_path / "bg.png"),
                 "--calibration", str(tmp_path / "gel.json"), "--out", str(tmp_path / "h.npy")]) == 0
    assert "press depth 0.7" in capsys.readouterr().out  # the held-out 5 mm ball, 0.70 mm deep
    assert main(["shape", "calibrate", "--mm-per-px", "0.0634", "--background", str(tmp_path / "bg.png"), *names,
                 "--out", str(tmp_path / "g2.json"), "--model", "spline"]) == 2
    assert "--model" in _error_line(capsys) and not (tmp_path / "g2.json").exists()
