"""tools/holdout_objects.py and tools/object_suite.py as a user runs them."""
from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest
from tkc_testing import REPO


def _tool(name: str):
    sys.path.insert(0, str(REPO / "tools"))
    spec = importlib.util.spec_from_file_location(name, REPO / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_height_maps_are_finite_and_distinct():
    maps = _tool("holdout_objects").height_maps()
    assert set(maps) == {"studs", "knurl", "wave", "qr", "hexnut", "screw", "scratches", "bar", "washer", "slanted", "hexhead",
                         "finegear", "peg", "notched"}
    for name, m in maps.items():
        assert m.shape == (680, 880) and np.isfinite(m).all() and np.ptp(m) > 0.1, name


def test_an_unknown_object_or_override_is_one_sentence(tmp_path, capsys):
    assert _tool("holdout_objects").main(["--out", str(tmp_path), "--objects", "teapot"]) == 2
    assert "unknown object(s) teapot; available:" in capsys.readouterr().err
    assert _tool("object_suite").cli(["--out", str(tmp_path), "--seeds", "1", "--tasks", "coin",
                                      "--", "task.object.path=1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("object_suite: task.object.path is not a config key") and "Traceback" not in err


@pytest.mark.slow
def test_a_held_out_part_converges_and_a_lattice_never_converges(tmp_path, capsys):
    mod = _tool("holdout_objects")
    assert mod.main(["--out", str(tmp_path), "--seeds", "2", "--objects", "qr", "studs"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines() if x.startswith("{")]
    by = {r["object"]: r for r in rows}
    assert by["qr"]["success_%"] == 100.0
    assert by["studs"]["false_convergence"] == 0 and by["studs"]["success_%"] == 0.0
    assert (tmp_path / "table.md").read_text().count("\n") == 4
