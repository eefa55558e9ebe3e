"""tools/shape_error.py --baseline: another checkout's table read beside this one's; a folder that
is not a tkc checkout, or whose tool fails, is one sentence."""
from __future__ import annotations

import argparse
import importlib.util

import pytest
from tkc_testing import REPO
from tkc.testing import assert_says


def _tool():
    spec = importlib.util.spec_from_file_location("shape_error", REPO / "tools" / "shape_error.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _args(base, **kw):
    return argparse.Namespace(baseline=str(base), tasks=kw.get("tasks", ["gear"]), depths=[0.5], seed=0)


def test_the_baselines_own_table_is_read_by_object_and_press(tmp_path):
    (tmp_path / "tools").mkdir()
    # a stand-in for the other checkout's tool: it prints its table for the arguments it is given
    (tmp_path / "tools" / "shape_error.py").write_text(
        "import sys\n"
        "a = sys.argv[1:]\n"
        "tasks = a[a.index('--tasks') + 1:a.index('--depths')]\n"
        "print('| object | press mm | RMS µm (contact) | max µm (contact) |')\n"
        "print('|---|---|---|---|')\n"
        "for i, t in enumerate(tasks):\n"
        "    print(f'| {t} | 0.50 | {10 + i}.5 | {90 + i}.0 |')\n"
        "print()\nprint('over 2 presses: ...')\n")
    rows = _tool().baseline_rows(_args(tmp_path, tasks=["gear", "block"]))
    assert set(rows) == {("gear", "0.50"), ("block", "0.50")}
    assert rows[("block", "0.50")]["RMS µm (contact)"] == "11.5" and rows[("gear", "0.50")]["max µm (contact)"] == "90.0"


def test_a_folder_without_the_tool_or_a_failing_tool_is_one_sentence(tmp_path):
    with pytest.raises(SystemExit) as e:
        _tool().baseline_rows(_args(tmp_path))
    assert_says(str(e.value), value=repr(str(tmp_path)), says=["has no tools/shape_error.py", "give a tkc checkout"])
    (tmp_path / "tools").mkdir()
    (tmp_path / "tools" / "shape_error.py").write_text("raise SystemExit('no renderer here')\n")
    with pytest.raises(SystemExit) as e:
        _tool().baseline_rows(_args(tmp_path))
    assert_says(str(e.value), value=repr(str(tmp_path)), says=["the baseline's tool failed", "no renderer here"])
