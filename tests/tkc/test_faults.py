"""Fault injection: a matrix of bad inputs and faults over the commands (images, keypoints,
demonstrations, datasets, overrides, paths, signals).

Every case runs the command in-process (``tkc.cli.main``) and asserts the exit code, exactly one
line on stderr (``tkc: error: ...``, no traceback), the status and reason in ``summary.json``
where a run folder exists, and that every file left behind in the output folders parses.

Tiers: each matrix keeps a few representative cases in the quick tier (``tiered(..., quick={...})``);
its other cases, closed loops and end-to-end runs are ``slow``. ``pytest -q`` (CI) runs them all.
"""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
from pathlib import Path

import cv2
import numpy as np
import pytest
from fault_helpers import assert_files_parse, one_error_line, run_tkc_inprocess as tkc, tiered


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A good run folder (its demo/ is a good demonstration) and a good 3-trial dataset."""
    root = tmp_path_factory.mktemp("faults")
    rc, out, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={root / 'good'}"])
    assert rc == 0, err
    rc, out, err = tkc(["dataset", root / "ds", "-n", "3", "--progress", "false"])
    assert rc == 0, err
    return root


@pytest.fixture
def demo(base, tmp_path):
    """A fresh copy of the good demonstration folder (inputs live under tmp_path/in)."""
    d = tmp_path / "in" / "demo"
    shutil.copytree(base / "good" / "demo", d)
    return d


@pytest.fixture
def dataset(base, tmp_path):
    d = tmp_path / "in" / "ds"
    shutil.copytree(base / "ds", d)
    return d


def _edit_json(path: Path, fn):
    meta = json.loads(path.read_text())
    new = fn(meta)
    path.write_text(json.dumps(meta if new is None else new))


def _set(key, value):
    def fn(m):
        m[key] = value
    return fn


def _del(key):
    def fn(m):
        m.pop(key, None)
    return fn


# ---- demonstrations (tkc run task.demo=BAD) ---------------------------------------------------

DEMO_FIELDS = [
    ("gripper_width_mm", "wide", "gripper_width_mm"),
    ("gripper_width_mm", None, "gripper_width_mm"),
    ("gripper_width_mm", True, "gripper_width_mm"),
    ("gripper_width_mm", [], "gripper_width_mm"),
    ("gripper_width_mm", {}, "gripper_width_mm"),
    ("gripper_width_mm", -1, "gripper_width_mm"),
    ("gripper_width_mm", float("inf"), "gripper_width_mm"),
    ("calibration", "oops", "calibration"),
    ("calibration", 5, "calibration"),
    ("calibration", [], "calibration"),
    ("calibration", True, "calibration"),
    ("calibration", {"mm_per_px": "x"}, "mm_per_px"),
    ("calibration", {"mm_per_px": -1}, "mm_per_px"),
    ("calibration", {"mm_per_px": [0.06]}, "mm_per_px"),
    ("calibration", {"center_px": [1]}, "center_px"),
    ("calibration", {"center_px": "mid"}, "center_px"),
    ("calibration", {"axes": [[1, 0]]}, "axes"),
    ("calibration", {"axes": "xy"}, "axes"),
    ("calibration", {"image_size": [0, 5]}, "image_size"),
    ("calibration", {"image_size": [240.5, 320]}, "image_size"),
    ("calibration", {"nosuch": 1}, "nosuch"),
    ("image", 5, "image"),
    ("image", None, "image"),
    ("image", "", "image"),
    ("image", True, "image"),
    ("image", [], "image"),
    ("image", "missing.png", "does not exist"),
    ("background", True, "background"),
    ("background", 5, "background"),
    ("background", [], "background"),
    ("background", "missing.png", "does not exist"),
    ("version", "1", "version"),
    ("version", 0, "version"),
    ("version", -1, "version"),
    ("version", 1.5, "version"),
    ("version", True, "version"),
    ("version", None, "version"),
    ("version", 2, "newer"),
    ("format", "other", "not a tkc demonstration"),
    ("format", 5, "not a tkc demonstration"),
    ("keypoints_uv", [], "keypoints_uv"),
    ("keypoints_uv", "x", "keypoints_uv"),
    ("keypoints_uv", None, "keypoints_uv"),
    ("keypoints_uv", [[1]], "keypoints_uv"),
    ("keypoints_uv", [[1, 2, 3]], "keypoints_uv"),
    ("keypoints_uv", [["a", "b"]], "keypoints_uv"),
    ("keypoints_uv", [[1, 2], [3]], "keypoints_uv"),
    ("keypoints_uv", [[True, 2]], "keypoints_uv"),
    ("keypoints_uv", [[-5, 10]], "outside"),
    ("keypoints_uv", [[1000, 10]], "outside"),
    ("task", 5, "task"),
    ("source", [], "source"),
    ("created", {}, "created"),
]


@pytest.mark.parametrize("key,value,expected", tiered(
    DEMO_FIELDS, [f"{k}={v!r}" for k, v, _ in DEMO_FIELDS],
    quick={"gripper_width_mm='wide'", "calibration={'mm_per_px': -1}", "image='missing.png'", "version=2",
           "keypoints_uv=[[1000, 10]]"}))
def test_demo_field_of_wrong_type_or_range(tmp_path, capsys, demo, key, value, expected):
    _edit_json(demo / "demo.json", _set(key, value))
    _run_bad_demo(tmp_path, capsys, demo, expected)


DEMO_FILES = [
    ("missing version", lambda d: _edit_json(d / "demo.json", _del("version")), "version"),
    ("missing format", lambda d: _edit_json(d / "demo.json", _del("format")), "not a tkc demonstration"),
    ("missing keypoints", lambda d: _edit_json(d / "demo.json", _del("keypoints_uv")), "keypoints_uv"),
    ("missing width", lambda d: _edit_json(d / "demo.json", _del("gripper_width_mm")), "gripper_width_mm"),
    ("top-level list", lambda d: (d / "demo.json").write_text("[1, 2]"), "not a JSON object"),
    ("top-level string", lambda d: (d / "demo.json").write_text('"demo"'), "not a JSON object"),
    ("top-level number", lambda d: (d / "demo.json").write_text("3"), "not a JSON object"),
    ("top-level null", lambda d: (d / "demo.json").write_text("null"), "not a JSON object"),
    ("truncated JSON", lambda d: (d / "demo.json").write_text('{"format": "tkc-demo", '), "not valid JSON"),
    ("empty JSON", lambda d: (d / "demo.json").write_text(""), "not valid JSON"),
    ("binary JSON", lambda d: (d / "demo.json").write_bytes(b"\xff\xfe\x00\x01"), "not valid JSON"),
    ("no demo.json", lambda d: (d / "demo.json").unlink(), "no demonstration"),
    ("corrupt goal.png", lambda d: (d / "goal.png").write_bytes(b"not a png"), "could not be read"),
    ("empty goal.png", lambda d: (d / "goal.png").write_bytes(b""), "could not be read"),
    ("truncated goal.png", lambda d: (d / "goal.png").write_bytes((d / "goal.png").read_bytes()[:200]),
     "could not be read"),
    ("goal.png is a folder", lambda d: ((d / "goal.png").unlink(), (d / "goal.png").mkdir()), "does not exist"),
    ("background of another size", lambda d: cv2.imwrite(str(d / "background.png"), np.zeros((10, 10, 3), np.uint8)),
     "background frame"),
    ("corrupt background.png", lambda d: (d / "background.png").write_bytes(b"\x89PNG\r\n\x1a\nxx"),
     "could not be read"),
    ("another mount's axes", lambda d: _edit_json(d / "demo.json", lambda m: m["calibration"].update(axes=[[1, 0], [0, 1]])),
     "was recorded with axes [[1,0],[0,1]] but the sensor is configured with axes [[1,0],[0,-1]]"),
]


@pytest.mark.parametrize("damage,expected", tiered(
    [c[1:] for c in DEMO_FILES], [c[0] for c in DEMO_FILES],
    quick={"truncated JSON", "no demo.json", "corrupt goal.png"}))
def test_demo_file_damaged(tmp_path, capsys, demo, damage, expected):
    damage(demo)
    _run_bad_demo(tmp_path, capsys, demo, expected)


@pytest.mark.parametrize("where", tiered([("nonexistent",), ("file",)], ["nonexistent", "file"], quick={"file"}))
def test_demo_path_that_is_no_demonstration(tmp_path, capsys, where):
    p = tmp_path / "in" / "x"
    if where == "file":
        p.parent.mkdir(parents=True)
        p.write_text("hello")
    _run_bad_demo(tmp_path, capsys, p, "no demonstration")


def _run_bad_demo(tmp_path, capsys, demo_path, expected):
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["run", f"task.demo={demo_path}", f"hydra.run.dir={run}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    assert expected in msg, msg
    s = summary(run)
    assert s["status"] == "error" and s["error"] == msg and s["success"] is False
    assert not (run / "iterations.jsonl").exists()  # refused before the loop started
    assert_files_parse(tmp_path / "out")


# ---- overrides (tkc run / tkc eval, single runs and sweeps) -------------------------------------

OVERRIDES = [
    (["task=nonexistent"], "the options are"),
    (["task=3"], "the options are"),
    (["task=[1,2]"], "the options are"),
    (["descriptor=null"], "the options are"),
    (["descriptor=nosuch"], "the options are"),
    (["solver=nosuch"], "the options are"),
    (["correspondence=nosuch"], "the options are"),
    (["sensor=nosuch"], "the options are"),
    (["robot=nosuch"], "the options are"),
    (["+experiment=nosuch"], "the options are"),
    (["=3"], "has no key"),
    (["loop.nosuch=1"], "loop.nosuch is not a config key"),
    (["nosuch=1"], "nosuch is not a config key"),
    (["safety.nosuch.deeper=1"], "not a config key"),
    (["seed=[1"], "override"),
    (["task.keypoints_uv=[[1,2]"], "override"),
    (["seed=abc"], "seed"),
    (["seed=-1"], "seed"),
    (["loop.tau_mm=abc"], "tau_mm"),
    (["loop.max_iters=abc"], "max_iters"),
    (["-m", "task=gear,nonexistent"], "the options are"),
    (["-m", "descriptor=sift,nosuch"], "the options are"),
    (["-m", "loop.nosuch=1,2"], "loop.nosuch is not a config key"),
    (["-m", "task=gear,3"], "the options are"),
    (["--cfg", "job", "-m"], "Only one of"),
    # bounded values (issue 21 item 8): each was accepted, "converged" off or crashed before
    (["loop.tau_mm=inf"], "loop.tau_mm must be a finite number > 0, got inf"),
    (["loop.tau_mm=nan"], "loop.tau_mm must be a finite number > 0, got nan"),
    (["safety.max_step_mm=inf"], "safety.max_step_mm must be a finite number > 0, got inf"),
    (["safety.max_total_deg=-inf"], "safety.max_total_deg must be a finite number > 0, got -inf"),
    (["confidence.min_score=inf"], "confidence.min_score must be a finite number, got inf"),
    (["loop.max_iters=1e308"], "loop.max_iters must be an integer in [1, 10000], got 1e+308"),
    (["loop.max_iters=inf"], "loop.max_iters must be an integer in [1, 10000], got inf"),
    (["seed=1180591620717411303424"], "seed must be in [0, 4294967296), got 1180591620717411303424"),
    (["seed=4294967296"], "seed must be in [0, 4294967296), got 4294967296"),
    (["pipeline.max_shift_mm=1e308"], "pipeline.max_shift_mm must be in (0, 25], got 1e+308"),
    (["pipeline.theta_step_deg=1e-5"], "pipeline.theta_step_deg must be in [0.1, 10], got 1e-05"),
    (["+task.pipeline.theta_step_deg=1e-5"], "task.pipeline.theta_step_deg must be in [0.1, 10], got 1e-05"),
    (["task.keypoints_uv=[[80,60],[nan,60]]"], "task.keypoints_uv[1][0] must be a finite number, got nan"),
    (["descriptor.blur_sigma=inf"], "descriptor.blur_sigma must be a finite number >= 0, got inf"),
    (["task.keypoints_uv=[[80,60],[80,60]]"],
     "the demonstration's keypoints 0 (80, 60) and 1 (80, 60) are 0.0 px apart, closer than 5 px: the rotation cannot "
     "be measured from them; solver 'ransac' needs them apart; give distinct keypoints (task.keypoints_uv, "
     "task.demo_keypoints_uv or tkc demo --keypoints)"),
    (["task.keypoints_uv=[[80,60],[83,63]]", "solver=two_point"], "are 4.2 px apart, closer than 5 px"),
]


@pytest.mark.parametrize("overrides,expected", tiered(
    OVERRIDES, [" ".join(o) for o, _ in OVERRIDES],
    quick={"task=nonexistent", "loop.nosuch=1", "seed=[1", "-m task=gear,nonexistent", "loop.tau_mm=inf",
           "loop.max_iters=1e308", "seed=1180591620717411303424", "pipeline.theta_step_deg=1e-5",
           "task.keypoints_uv=[[80,60],[80,60]]"}))
def test_bad_override(tmp_path, capsys, overrides, expected):
    out = tmp_path / "out"
    rc, _, err = tkc(["run", *overrides, f"hydra.run.dir={out / 'run'}", f"hydra.sweep.dir={out / 'sweep'}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    assert expected in msg, msg
    if "-m" in overrides:  # nothing ran: no job folder
        assert not list(out.glob("sweep/*/summary.json"))
    if (out / "run" / "summary.json").exists():
        s = summary(out / "run")
        assert s["status"] == "error" and s["error"] == msg
    assert_files_parse(out) if out.exists() else None


EVAL_OVERRIDES = [
    (["dataset.nosuch=1"], None),
    (["descriptor=nosuch"], "the options are"),
    (["eval.nosuch=1"], "not a config key"),
    (["task=3"], "the options are"),
    (["-m", "solver=ransac,nosuch"], "the options are"),
]


@pytest.mark.parametrize("overrides,expected", tiered(
    EVAL_OVERRIDES, [" ".join(o) for o, _ in EVAL_OVERRIDES], quick={"eval.nosuch=1"}))
def test_bad_eval_override(tmp_path, capsys, dataset, overrides, expected):
    out = tmp_path / "out"
    rc, _, err = tkc(["eval", f"dataset={dataset}", *overrides, f"hydra.run.dir={out / 'run'}",
                      f"hydra.sweep.dir={out / 'sweep'}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    assert expected is None or expected in msg, msg
    assert_files_parse(out) if out.exists() else None


# ---- output paths ---------------------------------------------------------------------------------

def test_run_dir_in_proc(tmp_path, capsys):
    rc, _, err = tkc(["run", "hydra.run.dir=/proc/tkc-no-such/run"], capsys)
    assert rc == 2 and "cannot write" in one_error_line(err)


def test_run_dir_below_a_regular_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    rc, _, err = tkc(["run", f"hydra.run.dir={tmp_path / 'f' / 'run'}"], capsys)
    assert rc == 2 and "cannot write" in one_error_line(err)
    assert (tmp_path / "f").read_text() == "x"


def test_sweep_dir_below_a_regular_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    rc, _, err = tkc(["run", "-m", "seed=0,1", f"hydra.sweep.dir={tmp_path / 'f' / 'sw'}"], capsys)
    assert rc == 2 and "cannot write" in one_error_line(err)


@pytest.mark.slow  # closed loop
def test_rerun_into_a_run_folder_is_refused_and_keeps_the_first_run(tmp_path, capsys, base):
    run = tmp_path / "out" / "run"
    shutil.copytree(base / "good", run)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name != ".tkc-lock"}  # the lock: its holder's pid
    rc, out, err = tkc(["run", "loop.max_iters=2", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    assert "already holds a run" in one_error_line(err)
    after = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name in before}
    assert after == before  # records, summary and config of the first run untouched
    assert_files_parse(run)


@pytest.mark.slow  # closed loop
def test_unexpected_exception_is_status_error_with_error_txt(tmp_path, capsys):
    run = tmp_path / "out" / "run"
    run.mkdir(parents=True)
    (run / "images").write_text("a file where the images folder goes")
    rc, _, err = tkc(["run", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
    assert rc == 1
    msg = one_error_line(err)
    assert "FileExistsError" in msg and "error.txt" in msg
    s = summary(run)
    assert s["status"] == "error" and s["error"] == msg and s["error_type"] == "FileExistsError"
    tb = (run / "error.txt").read_text()
    assert tb.startswith("Traceback") and "FileExistsError" in tb


def test_match_out_paths(tmp_path, capsys, base):
    g, c = base / "good" / "demo" / "goal.png", base / "good" / "images" / "iter_000.png"
    (tmp_path / "f").write_text("x")
    (tmp_path / "d").mkdir()
    for out, expected in [(tmp_path / "d", "is a folder"), (tmp_path / "f" / "m.png", "is a file, not a folder"),
                          ("/proc/tkc-no-such/m.png", "not writable"), (tmp_path / "m.txt", "image extension")]:
        rc, so, err = tkc(["match", g, c, "-k", "79,61", "240,61", "--out", out], capsys)
        assert rc == 2 and expected in one_error_line(err), (out, err)
        assert so == ""


@pytest.mark.parametrize("args,expected", tiered([
    (["--out", "{f}/rep"], "is a file"),
    (["--out", "/proc/tkc-no-such"], "not writable"),
    (["{nodir}"], "is not a folder"),
    (["{empty}"], "no job folders"),
    (["--gross-mm", "-1"], "--gross-mm"),
    (["--gross-mm", "0"], "--gross-mm"),
    (["--gross-mm", "abc"], "--gross-mm"),
    (["--gross-mm", "nan"], "--gross-mm"),
    (["--nosuch"], "unrecognized arguments"),
], ["out-below-file", "out-proc", "no-dir", "empty-dir", "gross-neg", "gross-0", "gross-abc", "gross-nan", "unknown"],
    quick={"out-below-file", "empty-dir", "gross-nan"}))
def test_report_arguments(tmp_path, capsys, base, args, expected):
    (tmp_path / "f").write_text("x")
    (tmp_path / "empty").mkdir()
    sweep = tmp_path / "sweep"
    shutil.copytree(base / "good", sweep / "0")
    args = [a.format(f=tmp_path / "f", nodir=tmp_path / "nodir", empty=tmp_path / "empty") for a in args]
    dirs = [] if any(str(tmp_path) in a and "--out" not in args for a in args) else [sweep]
    rc, out, err = tkc(["report", *dirs, *args], capsys)
    assert rc == 2 and expected in one_error_line(err), err


def test_report_names_every_job_it_leaves_out(tmp_path, capsys, base):
    sweep = tmp_path / "sweep"
    shutil.copytree(base / "good", sweep / "0")
    (sweep / "1").mkdir()
    (sweep / "1" / "summary.json").write_text('{"status": "conv')
    (sweep / "2").mkdir()
    (sweep / "2" / "summary.json").write_text("[1, 2]")
    rc, out, err = tkc(["report", sweep, "--no-plots"], capsys)
    assert rc == 0
    warned = [s for s in err.splitlines() if s.strip()]
    assert len(warned) == 2 and all("left out" in w for w in warned)
    assert "1/summary.json" in warned[0] and "not valid JSON" in warned[0]
    assert "2/summary.json" in warned[1] and "not an object" in warned[1]
    assert "from 1 jobs" in out
    assert_files_parse(sweep / "0")


@pytest.mark.parametrize("args,expected", tiered([
    (["{f}/ds"], "is a file"),
    (["/proc/tkc-no-such/ds"], "not writable"),
    (["{ds}"], "already holds a dataset"),
    (["{full}"], "not empty"),
    (["{new}", "--trials", "0"], "--trials"),
    (["{new}", "-n", "abc"], "--trials"),
    (["{new}", "--seed", "-1"], "--seed"),
    (["{new}", "--range-mm", "-1"], "--range-mm"),
    (["{new}", "--theta-deg", "nan"], "--theta-deg"),
    (["{new}", "--progress", "maybe"], "--progress"),
    (["{new}", "--nosuch"], "unknown option"),
    (["{new}", "--task", "nosuch"], "the options are"),
    (["{new}", "loop.nosuch=1"], "not a config key"),
    (["{new}", "robot=nosuch"], "the options are"),
    (["{new}", "--seed", str(2**70)], f"argument --seed: '{2**70}' is not a seed in [0, 4294967296)"),
], ["below-file", "proc", "existing", "non-empty", "trials-0", "trials-abc", "seed-neg", "range-neg",
    "theta-nan", "progress", "unknown-option", "task", "key", "robot", "seed-2**70"],
    quick={"below-file", "existing", "trials-0", "theta-nan", "key"}))
def test_dataset_arguments(tmp_path, capsys, dataset, args, expected):
    (tmp_path / "f").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    args = [a.format(f=tmp_path / "f", ds=dataset, full=tmp_path / "full", new=tmp_path / "out" / "new") for a in args]
    rc, out, err = tkc(["dataset", *args, "--progress", "false"] if "--progress" not in args else ["dataset", *args], capsys)
    assert rc == 2 and expected in one_error_line(err), err
    assert (dataset / "dataset.json").is_file()
    assert_files_parse(dataset)


@pytest.mark.parametrize("cache", tiered([("{f}/cache",), ("/proc/tkc-no-such/cache",)], ["below-file", "proc"],
                                          quick={"below-file"}))
def test_eval_cache_dir_checked_before_work(tmp_path, capsys, dataset, cache):
    (tmp_path / "f").write_text("x")
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["eval", f"dataset={dataset}", f"eval.cache_dir={cache.format(f=tmp_path / 'f')}",
                      f"hydra.run.dir={run}"], capsys)
    msg = one_error_line(err)
    assert rc == 2 and "eval.cache_dir" in msg
    s = summary(run)
    assert s["status"] == "error" and s["error"] == msg
    assert not (run / "predictions.csv").exists()
    assert_files_parse(tmp_path / "out")


@pytest.mark.slow  # end-to-end eval
def test_a_failing_cache_write_warns_and_keeps_the_results(tmp_path, capsys, dataset):
    cache = tmp_path / "out" / "cache"
    rc, _, err = tkc(["eval", f"dataset={dataset}", f"eval.cache_dir={cache}", f"hydra.run.dir={tmp_path / 'out' / 'a'}"],
                     capsys)
    assert rc == 0, err
    (entry,) = cache.glob("matches-*.npz")
    entry.unlink()
    entry.mkdir()  # the entry's name is taken by a folder: the write fails after every trial was computed
    (entry / "keep").write_text("x")
    run = tmp_path / "out" / "b"
    rc, out, err = tkc(["eval", f"dataset={dataset}", f"eval.cache_dir={cache}", f"hydra.run.dir={run}"], capsys)
    assert rc == 0
    (line,) = [s for s in err.splitlines() if s.strip()]
    assert "warning: could not write the matches cache" in line and "results are kept" in line
    s = summary(run)
    assert s["status"] == "ok" and s["n"] == 3 and s["cache"] == "write failed"
    assert (run / "predictions.csv").is_file()
    shutil.rmtree(entry)
    assert_files_parse(tmp_path / "out")


@pytest.mark.parametrize("args,expected", tiered([
    (["--real", "/nonexistent"], "--real"),
    (["--out", "{d}"], "is a folder"),
    (["--out", "{f}/x.png"], "is a file"),
    (["--json", "{f}/x.json"], "is a file"),
    (["--every", "0"], "--every"),
    (["--every", "abc"], "--every"),
    (["--ball-radius-mm", "-1"], "--ball-radius-mm"),
], ["real", "out-dir", "out-below-file", "json-below-file", "every-0", "every-abc", "radius"],
    quick={"real", "out-below-file", "every-0"}))
def test_sim_check_arguments(tmp_path, capsys, args, expected):
    (tmp_path / "f").write_text("x")
    (tmp_path / "d").mkdir()
    args = [a.format(f=tmp_path / "f", d=tmp_path / "d") for a in args]
    rc, out, err = tkc(["sim-check", *args], capsys)
    assert rc == 2 and expected in one_error_line(err), err
    assert "picture:" not in out


@pytest.mark.parametrize("args,expected", tiered([
    (["--size", "abc"], "--size"),
    (["--size", "0x5"], "--size"),
    (["--size", "240x"], "--size"),
    (["--repeats", "0"], "--repeats"),
    (["--threads", "-1"], "--threads"),
    (["--keypoints", "x"], "--keypoints"),
    (["--model", "nosuch"], "--model"),
    (["--json", "/proc/tkc-no-such/b.json"], "--json file"),
], ["size-abc", "size-0", "size-half", "repeats-0", "threads-neg", "keypoints-x", "model", "json-proc"],
    quick={"size-abc", "repeats-0", "model", "json-proc"}))
def test_bench_arguments(capsys, args, expected):
    rc, out, err = tkc(["bench", *args], capsys)
    assert rc == 2 and expected in one_error_line(err), err


# ---- images and keypoints (tkc match) -----------------------------------------------------------

MATCH = [
    ("goal missing", ["{x}/none.png", "{cur}", "-k", "79,61", "240,61"], "does not exist"),
    ("current missing", ["{goal}", "{x}/none.png", "-k", "79,61", "240,61"], "does not exist"),
    ("goal corrupt", ["{bad}", "{cur}", "-k", "79,61", "240,61"], "could not be read"),
    ("current corrupt", ["{goal}", "{bad}", "-k", "79,61", "240,61"], "could not be read"),
    ("current empty", ["{goal}", "{empty}", "-k", "79,61", "240,61"], "could not be read"),
    ("goal is a folder", ["{x}", "{cur}", "-k", "79,61", "240,61"], "does not exist"),
    ("keypoint letters", ["{goal}", "{cur}", "-k", "a,b", "240,61"], "must be u,v"),
    ("keypoint one number", ["{goal}", "{cur}", "-k", "79", "240,61"], "must be u,v"),
    ("keypoint three numbers", ["{goal}", "{cur}", "-k", "1,2,3", "240,61"], "must be u,v"),
    ("negative keypoint", ["{goal}", "{cur}", "-k", "-5,61", "240,61"], "outside"),
    ("negative keypoint with =", ["{goal}", "{cur}", "--keypoints=-5,61", "240,61"], "outside"),
    ("keypoint beyond the image", ["{goal}", "{cur}", "-k", "1000,61", "240,61"], "outside"),
    ("no keypoints", ["{goal}", "{cur}"], "--keypoints"),
    ("unknown option", ["{goal}", "{cur}", "-k", "79,61", "240,61", "--nosuch"], "unknown option"),
    ("unknown descriptor", ["{goal}", "{cur}", "-k", "79,61", "240,61", "--descriptor", "nosuch"], "the options are"),
    ("unknown key", ["{goal}", "{cur}", "-k", "79,61", "240,61", "loop.nosuch=1"], "loop.nosuch"),
    ("group not a name", ["{goal}", "{cur}", "-k", "79,61", "240,61", "solver=3"], "the options are"),
    ("bad override syntax", ["{goal}", "{cur}", "-k", "79,61", "240,61", "seed=[1"], "override"),
    ("current of another size", ["{goal}", "{small}", "-k", "79,61", "240,61"], None),
]


@pytest.mark.parametrize("args,expected", tiered(
    [c[1:] for c in MATCH], [c[0] for c in MATCH],
    quick={"goal corrupt", "keypoint letters", "keypoint beyond the image", "unknown key"}))
def test_match_bad_images_and_keypoints(tmp_path, capsys, base, args, expected):
    x = tmp_path / "in"
    x.mkdir()
    (x / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40)
    (x / "empty.png").write_bytes(b"")
    cv2.imwrite(str(x / "small.png"), np.zeros((60, 80, 3), np.uint8))
    fmt = dict(x=x, goal=base / "good" / "demo" / "goal.png", cur=base / "good" / "images" / "iter_000.png",
               bad=x / "bad.png", empty=x / "empty.png", small=x / "small.png")
    out = tmp_path / "out" / "m.png"
    rc, so, err = tkc(["match", *[a.format(**fmt) for a in args], "--out", out], capsys)
    msg = one_error_line(err)
    assert rc == 2, err
    assert expected is None or expected in msg, msg
    assert "libpng" not in err
    assert "++task.pipeline" not in msg  # never an override the user did not type
    assert not out.exists()


@pytest.mark.slow  # end-to-end match
def test_match_json_prints_only_json(tmp_path, capsys, base):
    out = tmp_path / "m.png"
    rc, so, err = tkc(["match", base / "good" / "demo" / "goal.png", base / "good" / "images" / "iter_000.png",
                       "-k", "79,61", "240,61", "--json", "--out", out], capsys)
    assert rc == 0, err
    rec = json.loads(so)  # the whole of stdout is one JSON document
    assert rec["figure"] == str(out) and out.is_file()


# ---- datasets (tkc eval dataset=BAD) -------------------------------------------------------------

def _csv(text):
    return lambda d: (d / "trials.csv").write_text(text)


HEADER = "trial,image,x_mm,z_mm,theta_deg\n"
DATASETS = [
    ("no dataset.json", lambda d: (d / "dataset.json").unlink(), "no dataset"),
    ("dataset.json list", lambda d: (d / "dataset.json").write_text("[]"), "not a JSON object"),
    ("dataset.json truncated", lambda d: (d / "dataset.json").write_text('{"format": '), "not valid JSON"),
    ("dataset.json binary", lambda d: (d / "dataset.json").write_bytes(b"\xff\xfe"), "not valid JSON"),
    ("format other", lambda d: _edit_json(d / "dataset.json", _set("format", "x")), "not a tkc dataset"),
    ("version string", lambda d: _edit_json(d / "dataset.json", _set("version", "1")), "version"),
    ("version 0", lambda d: _edit_json(d / "dataset.json", _set("version", 0)), "version"),
    ("version newer", lambda d: _edit_json(d / "dataset.json", _set("version", 9)), "newer"),
    ("version missing", lambda d: _edit_json(d / "dataset.json", _del("version")), "version"),
    ("task number", lambda d: _edit_json(d / "dataset.json", _set("task", 5)), "task"),
    ("source unknown", lambda d: _edit_json(d / "dataset.json", _set("source", "moon")), "source"),
    ("no trials.csv", lambda d: (d / "trials.csv").unlink(), "no trials.csv"),
    ("trials.csv empty", _csv(""), "lacks column"),
    ("trials.csv missing column", _csv("trial,image,x_mm\n0,images/000000.png,1\n"), "lacks column"),
    ("x_mm letters", _csv(HEADER + "0,images/000000.png,abc,1,0\n"), "'x_mm' holds 'abc'"),
    ("z_mm empty", _csv(HEADER + "0,images/000000.png,1,,0\n"), "'z_mm' is empty"),
    ("theta nan", _csv(HEADER + "0,images/000000.png,1,1,nan\n"), "finite"),
    ("x inf", _csv(HEADER + "0,images/000000.png,inf,1,0\n"), "finite"),
    ("trial fractional", _csv(HEADER + "1.5,images/000000.png,1,1,0\n"), "'trial' holds '1.5'"),
    ("short row", _csv(HEADER + "0,images/000000.png\n"), "is empty"),
    ("image missing", _csv(HEADER + "0,images/none.png,1,1,0\n"), "does not exist"),
    ("image empty", _csv(HEADER + "0,,1,1,0\n"), "'image' is empty"),
    ("repeated trial", _csv(HEADER + "0,images/000000.png,1,1,0\n0,images/000001.png,1,1,0\n"), "repeats"),
    ("no trials", _csv(HEADER), "no trials"),
    ("binary trials.csv", lambda d: (d / "trials.csv").write_bytes(b"\xff\xfe\x00garbage"), "trials.csv"),
    ("corrupt trial image", lambda d: (d / "images" / "000001.png").write_bytes(b"xx"), "could not be read"),
    ("trial image of another size",
     lambda d: cv2.imwrite(str(d / "images" / "000001.png"), np.zeros((10, 10, 3), np.uint8)), "is 10x10x3"),
    ("demo broken", lambda d: _edit_json(d / "demo" / "demo.json", _set("gripper_width_mm", "wide")),
     "gripper_width_mm"),
    ("demo missing", lambda d: shutil.rmtree(d / "demo"), "no demonstration"),
]


@pytest.mark.parametrize("damage,expected", tiered(
    [c[1:] for c in DATASETS], [c[0] for c in DATASETS], quick={"dataset.json truncated", "trials.csv missing column"}))
def test_eval_bad_dataset(tmp_path, capsys, dataset, damage, expected):
    damage(dataset)
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["eval", f"dataset={dataset}", f"hydra.run.dir={run}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    assert expected in msg, msg
    s = summary(run)
    assert s["status"] == "error" and s["error"] == msg
    assert_files_parse(tmp_path / "out")


def test_eval_without_a_dataset(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no default dataset folder here
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["eval", f"hydra.run.dir={run}"], capsys)
    assert rc == 2 and "dataset" in one_error_line(err)
    assert summary(run)["status"] == "error"


# ---- commands ------------------------------------------------------------------------------------

@pytest.mark.parametrize("args,expected", [
    (["nosuch"], "unknown command"),
    (["plugins", "--nosuch"], None),
], ids=["unknown-command", "plugins-unknown-flag"])
def test_commands(capsys, args, expected):
    rc, out, err = tkc(args, capsys)
    if expected is None:  # tolerated flags: no traceback either way
        assert "Traceback" not in err
        return
    assert rc == 2 and expected in one_error_line(err)


# ---- finite or nothing: plugins returning NaN / inf (tkc run with a third-party distribution) ----

NONFINITE_RUNS = [
    (["solver=bad_solver", "+experiment=paper"], r"solver 'bad_solver' returned a non-finite pose \(nan mm, "),
    (["solver=bad_solver", "pipeline.contact=false"], r"solver 'bad_solver' returned a non-finite pose \(nan mm, "),
    (["solver=bad_solver"], r"solver 'bad_solver' returned a non-finite pose \(nan mm, "),
    (["solver=bad_solver", "solver.value='inf'", "pipeline.contact=false"], r"non-finite pose \(inf mm, "),
    (["correspondence=bad_corr", "+experiment=paper"], r"correspondence 'bad_corr' returned a non-finite match for 2 of 2"),
    (["correspondence=bad_corr"], r"correspondence 'bad_corr' returned a non-finite match"),
]


@pytest.mark.parametrize("overrides,reason", NONFINITE_RUNS,
                         ids=["solver-paper", "solver-no-contact", "solver-contact", "solver-inf", "corr-paper", "corr"])
def test_a_plugin_returning_nan_never_moves_the_robot(tmp_path, tkc_cli, overrides, reason):
    """Before: 'iter 0: dP = (+nan mm, ...) -> release, shift, re-grasp' twice, exit 0, NaN tokens
    in summary.json. Now: refused at iteration 0 with the stage named, nothing moved."""
    from fault_helpers import nonfinite_site

    site = nonfinite_site(tmp_path / "site")
    r = tkc_cli(["run", "task=gear", "loop.max_iters=2", *overrides, "hydra.run.dir=out"], cwd=tmp_path,
                env={"PYTHONPATH": str(site)})
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "nan mm" not in r.stdout.split("->")[0] and "release, shift" not in r.stdout, r.stdout
    s = summary(tmp_path / "out")
    assert s["status"] == "refused" and s["iterations"] == 1 and re.search(reason, s["reason"]), s
    assert s["total_motion"] == {"x_mm": 0.0, "z_mm": 0.0, "theta_deg": 0.0}
    assert s["final_true_offset"] == s["initial_true_offset"]  # the simulated gripper never moved
    rec = [json.loads(l) for l in (tmp_path / "out" / "iterations.jsonl").read_text().splitlines()]
    assert len(rec) == 1 and rec[0]["action"] == "refused" and rec[0]["kind"] == "refused" and "command_sent" not in rec[0]
    assert_files_parse(tmp_path / "out")  # standard JSON everywhere: no NaN or Infinity token


def test_a_descriptor_returning_nan_for_the_goal_is_one_sentence(tmp_path, tkc_cli):
    from fault_helpers import nonfinite_site

    site = nonfinite_site(tmp_path / "site")
    r = tkc_cli(["run", "task=gear", "descriptor=bad_desc", "hydra.run.dir=out"], cwd=tmp_path,
                env={"PYTHONPATH": str(site)})
    assert r.returncode == 2
    assert one_error_line(r.stderr) == ("descriptor 'bad_desc' returned non-finite descriptors (NaN or inf) for the goal "
                                        "image (a bug in the descriptor plugin); pick another descriptor")
    assert summary(tmp_path / "out")["error_type"] == "ConfigError"
    assert_files_parse(tmp_path / "out")


# ---- signals and crashes -------------------------------------------------------------------------

class _SigintAt:
    """Sends the process a real SIGINT at the n-th call of a device method (the hardware boundary)."""

    def __init__(self, monkeypatch, cls, method: str, n: int) -> None:
        self.calls, self.instances = 0, []
        orig = getattr(cls, method)
        probe = self

        def wrapped(obj, *a, **kw):
            probe.instances.append(obj)
            probe.calls += 1
            if probe.calls == n:
                os.kill(os.getpid(), signal.SIGINT)
            return orig(obj, *a, **kw)

        monkeypatch.setattr(cls, method, wrapped)


def _connected(dev) -> bool:
    return bool(getattr(dev, "is_connected", getattr(dev, "_connected", False)))


@pytest.mark.slow  # closed loop
@pytest.mark.parametrize("n", [4, 8])
def test_ctrl_c_during_a_run(tmp_path, capsys, monkeypatch, n):
    from tkc_sim.robot import SimRobot
    from tkc_sim.sensor import SimSensor

    # captures 1 and 2: the demo's background and goal; then per iteration the open-finger frame
    # and the image (n = 4, 8: the images of iterations 0 and 2)
    sig = _SigintAt(monkeypatch, SimSensor, "capture", n)
    moves = _SigintAt(monkeypatch, SimRobot, "move_relative", 10**6)
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["run", "loop.max_iters=6", "loop.tau_mm=0.001", "loop.tau_deg=0.001",
                        f"hydra.run.dir={run}"], capsys)
    assert rc == 130
    msg = one_error_line(err)
    kept = (n - 4) // 2
    assert msg == f"interrupted during iteration {kept}; {kept} record(s) kept in {str(run)!r}"
    s = summary(run)
    assert s["status"] == "interrupted" and s["error"] == msg and s["success"] is False
    log = run / "iterations.jsonl"
    assert (len(log.read_text().splitlines()) if log.exists() else 0) == kept
    assert sig.instances and not any(_connected(d) for d in sig.instances)  # sensor released
    assert all(not _connected(r) for r in moves.instances)  # robot disconnected
    assert_files_parse(tmp_path / "out")


@pytest.mark.slow  # closed loop
def test_ctrl_c_during_a_move(tmp_path, capsys, monkeypatch):
    from tkc_sim.robot import SimRobot

    sig = _SigintAt(monkeypatch, SimRobot, "move_relative", 1)
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["run", "loop.max_iters=6", "loop.tau_mm=0.001", "loop.tau_deg=0.001",
                        f"hydra.run.dir={run}"], capsys)
    assert rc == 130
    msg = one_error_line(err)
    assert msg.startswith("interrupted during iteration 1;")  # the record of the step was written before the move
    assert summary(run)["status"] == "interrupted"
    assert sig.instances and not any(_connected(d) for d in sig.instances)
    assert_files_parse(tmp_path / "out")


@pytest.mark.slow  # end-to-end dataset
def test_ctrl_c_during_dataset_generation_leaves_a_valid_dataset(tmp_path, capsys, monkeypatch):
    from tkc.eval.dataset import read_dataset
    from tkc_sim.sensor import SimSensor

    _SigintAt(monkeypatch, SimSensor, "capture", 6)
    out = tmp_path / "out" / "ds"
    rc, so, err = tkc(["dataset", out, "-n", "50", "--progress", "false"], capsys)
    assert rc == 130
    msg = one_error_line(err)
    ds = read_dataset(out)
    assert f"after {len(ds)} trial(s)" in msg and len(ds) >= 1
    assert sorted(p.name for p in (out / "images").iterdir()) == [Path(t.image).name for t in ds.trials]
    # marked as such (before: "protocol.trials": 50 over fewer rows, and tkc eval called it ok)
    assert ds.meta["interrupted"] is True and ds.meta["trials_written"] == len(ds) < ds.meta["protocol"]["trials"]
    assert ds.partial == f"its writing was interrupted after {len(ds)} of 50 trials"
    assert_files_parse(out)


@pytest.mark.slow  # end-to-end eval
def test_ctrl_c_during_eval(tmp_path, capsys, monkeypatch, dataset):
    from tkc.eval import dataset as dataset_mod

    orig = dataset_mod.Dataset.image
    calls = []

    def image(self, i):
        calls.append(i)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)
        return orig(self, i)

    monkeypatch.setattr(dataset_mod.Dataset, "image", image)
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["eval", f"dataset={dataset}", f"hydra.run.dir={run}"], capsys)
    assert rc == 130
    msg = one_error_line(err)
    assert msg.startswith("interrupted")
    s = summary(run)
    assert s["status"] == "interrupted" and s["error"] == msg
    assert s["kind"] == "eval" and s["choices"]["solver"]  # placed in its configuration by tkc report
    assert_files_parse(tmp_path / "out")


@pytest.mark.slow  # closed-loop sweep
def test_sweep_with_crashing_jobs_still_writes_its_tables(tmp_path, capsys, demo, base):
    bad_types = tmp_path / "in" / "bad_types"
    shutil.copytree(demo, bad_types)
    _edit_json(bad_types / "demo.json", _set("gripper_width_mm", "wide"))
    bad_json = tmp_path / "in" / "bad_json"
    shutil.copytree(demo, bad_json)
    (bad_json / "demo.json").write_text("{")
    sweep = tmp_path / "out" / "sweep"
    rc, out, err = tkc(["run", "-m", f"task.demo={demo},{bad_types},{bad_json}", "loop.max_iters=1",
                        f"hydra.sweep.dir={sweep}"], capsys)
    assert rc == 1
    assert "Traceback" not in err
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["status"] for r in rows] == ["converged" if rows[0]["status"] == "converged" else rows[0]["status"],
                                           "error", "error"]
    assert "gripper_width_mm" in rows[1]["error"] and "not valid JSON" in rows[2]["error"]
    table = list(csv.DictReader((sweep / "table.csv").open()))
    assert sum(int(r["errors"]) for r in table) == 2
    assert_files_parse(sweep)


def test_corrupt_png_prints_only_tkcs_sentence(tmp_path, tkc_cli, base):
    """libpng writes to file descriptor 2 itself: only a subprocess sees it."""
    b = bytearray((base / "good" / "demo" / "goal.png").read_bytes())
    for i in range(200, 400):
        b[i] ^= 0x55  # a damaged IDAT: libpng complains while decoding
    (tmp_path / "crc.png").write_bytes(bytes(b))
    p = tkc_cli(["match", str(tmp_path / "crc.png"), str(base / "good" / "images" / "iter_000.png"),
                 "-k", "79,61", "240,61", "--out", str(tmp_path / "m.png")], cwd=tmp_path)
    assert p.returncode == 2
    assert "could not be read" in one_error_line(p.stderr) and "libpng" not in p.stderr


@pytest.mark.parametrize("what,expected", tiered(
    [("folder", "is a folder"), ("garbage", "not a readable PyTorch checkpoint"), ("missing", "does not exist")],
    ["folder", "garbage", "missing"], quick={"garbage"}))
def test_dino_weights(tmp_path, capsys, what, expected):
    w = tmp_path / "in" / "w.pth"
    w.parent.mkdir()
    if what == "folder":
        w.mkdir()
    elif what == "garbage":
        w.write_bytes(b"garbage!")
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", "descriptor=dino_vits8", f"descriptor.weights={w}", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert expected in msg and not msg.endswith(("-", "_"))  # a quoted error is cut at a word
    s = summary(run)
    assert s["status"] == "error" and s["error"] == msg
    assert_files_parse(tmp_path / "out")


@pytest.mark.slow  # closed-loop sweep
def test_ctrl_c_in_a_sweep_ends_it_and_writes_the_tables_so_far(tmp_path, capsys, monkeypatch):
    from tkc_sim.sensor import SimSensor

    # job 0: background, goal, the open-finger frame, 1 iteration (4 captures); job 1 is
    # interrupted at its 2nd capture
    _SigintAt(monkeypatch, SimSensor, "capture", 6)
    sweep = tmp_path / "out" / "sweep"
    rc, out, err = tkc(["run", "-m", "seed=0,1,2", "loop.max_iters=1", f"hydra.sweep.dir={sweep}"], capsys)
    assert rc == 130
    msg = one_error_line(err)
    assert msg.startswith("interrupted during iteration 0") and "tables of 2 job(s) so far" in msg
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["status"] for r in rows][1:] == ["interrupted"] and len(rows) == 2
    assert not (sweep / "2").exists()  # the sweep ended
    assert_files_parse(sweep)


def _into_a_closed_pipe(args: list[str], cwd: Path) -> tuple[int, str]:
    """``tkc ARGS`` with stdout a pipe whose reader has already gone (every write fails with EPIPE,
    as after ``| head -1``): ``(exit code, stderr)``."""
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run([str(Path(sys.executable).with_name("tkc")), *args], cwd=cwd, stdout=w,
                           stderr=subprocess.PIPE, text=True, timeout=300, env={**os.environ, "HYDRA_FULL_ERROR": "0"})
    finally:
        os.close(w)
    return p.returncode, p.stderr


@pytest.mark.slow  # a subprocess
def test_a_reader_that_goes_away_does_not_stop_the_run(tmp_path):
    """``tkc run ... | head -1``: the run goes on to its end with its records (before: status
    error, BrokenPipeError after iteration 0), nothing on stderr."""
    rc, err = _into_a_closed_pipe(["run", "task=gear", "loop.max_iters=3", "hydra.run.dir=out"], tmp_path)
    assert rc == 0 and err == "", err
    s = summary(tmp_path / "out")
    assert s["status"] == "converged" and s["iterations"] >= 2, s
    assert not (tmp_path / "out" / "error.txt").exists()


@pytest.mark.slow  # a subprocess
@pytest.mark.parametrize("args", [["run", "--help"], ["plugins"], ["--help"]], ids=" ".join)
def test_output_into_a_closed_pipe_is_quiet(tmp_path, args):
    """``tkc run --help | head -1`` (before: "cannot write 'the output folder' (Broken pipe)")."""
    rc, err = _into_a_closed_pipe(args, tmp_path)
    assert rc == 0 and err == "", err

# ---- one writer per run folder (an OS file lock) ---------------------------------------------------

HOLD = """
import sys, time
from tkc.fsutil import folder_lock
with folder_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(120)
"""


def _holder(folder: Path):
    """Another real process holding ``folder``'s lock (as a running ``tkc run`` does)."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_a_second_run_into_a_locked_run_folder_is_refused_before_writing(tmp_path, capsys):
    run = tmp_path / "out" / "run"
    holder = _holder(run)
    try:
        rc, out, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
        assert rc == 2
        assert one_error_line(err) == (f"the run folder {str(run)!r} is in use by another tkc process (pid {holder.pid}); "
                                       f"give a new hydra.run.dir or wait for it to end")
        assert {p.name for p in run.iterdir()} <= {".hydra", "run.log", ".tkc-lock"}  # nothing of tkc's (Hydra's own)
    finally:
        holder.kill()
        holder.wait()


def test_an_eval_job_without_summary_is_running_while_locked_then_killed(tmp_path):
    """An eval job folder (Hydra's job name ``eval``, a config.yaml, no summary.json): ``running``
    while a process holds its lock, ``killed`` once none does (the real SIGKILL: test_signals.py)."""
    from tkc.eval.table import job_rows, killed_runs
    from tkc.fsutil import folder_lock

    job = tmp_path / "sw" / "0"
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "hydra.yaml").write_text("hydra:\n  job:\n    name: eval\n")
    (job / "config.yaml").write_text("dataset: ds\ntask:\n  name: gear\n")
    with folder_lock(job):
        assert [(r["kind"], r["status"]) for r in job_rows([tmp_path / "sw"])] == [("eval", "running")]
        assert killed_runs([tmp_path / "sw"]) == []
    [row] = job_rows([tmp_path / "sw"])
    assert (row["kind"], row["status"], row["dataset"]) == ("eval", "killed", "ds")
    assert killed_runs([tmp_path / "sw"]) == [(str(job), None)]
    (job / ".hydra" / "hydra.yaml").write_text("hydra:\n  job:\n    name: run\n")  # a run's folder: records count
    assert job_rows([tmp_path / "sw"]) == []


def test_forwarding_signals_to_launcher_workers_is_undone(tmp_path, monkeypatch):
    """The launching process of a parallel sweep replaces the SIGINT/SIGTERM/SIGHUP handlers and
    quiets the resource tracker's warning for its workers; both are restored at the sweep's end."""
    from tkc import jobguard

    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    outer = {sig: signal.signal(sig, signal.SIG_DFL) for sig in sigs}  # whatever the test runner set
    try:
        jobguard.forward_signals(tmp_path)
        try:
            assert all(signal.getsignal(sig) not in (signal.SIG_DFL, None) for sig in sigs)
            assert os.environ["PYTHONWARNINGS"] == jobguard.TRACKER_QUIET
            assert jobguard.PARALLEL["sweep_dir"] == str(tmp_path)
        finally:
            jobguard.stop_forwarding()
        assert all(signal.getsignal(sig) is signal.SIG_DFL for sig in sigs)
        assert "PYTHONWARNINGS" not in os.environ and jobguard.PARALLEL == {}
    finally:
        for sig, handler in outer.items():
            signal.signal(sig, handler)


@pytest.mark.parametrize("umask", [0o022, 0o027], ids=["umask022", "umask027"])
def test_files_written_whole_get_the_mode_of_the_umask(tmp_path, umask):
    """Before: summary.json, dataset.json, results.csv and the tables got the temporary file's 0600."""
    from tkc.eval.table import write_csv
    from tkc.fsutil import atomic_write_text

    old = os.umask(umask)
    try:
        paths = [atomic_write_text(tmp_path / "summary.json", "{}"), write_csv([{"a": 1}], tmp_path / "results.csv")]
    finally:
        os.umask(old)
    assert [p.stat().st_mode & 0o777 for p in paths] == [0o666 & ~umask] * 2


def test_the_lock_of_a_killed_run_is_released(tmp_path, capsys):
    """SIGKILL: the OS drops the lock; the folder (no records yet) can be run into."""
    run = tmp_path / "out" / "run"
    holder = _holder(run)
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    rc, out, err = tkc(["run", "task=gear", "loop.max_iters=1", f"hydra.run.dir={run}"], capsys)
    assert rc == 0, err
    assert summary(run)["iterations"] == 1
    assert_files_parse(run)


def test_a_refused_rerun_writes_no_summary(tmp_path, capsys, base):
    """A run folder holding records but no summary (its run was SIGKILLed): the rerun is refused
    and writes nothing there (before: a summary.json of the refused rerun replaced history)."""
    run = tmp_path / "out" / "run"
    shutil.copytree(base / "good", run)
    (run / "summary.json").unlink()
    rc, out, err = tkc(["run", "loop.max_iters=2", f"hydra.run.dir={run}"], capsys)
    assert rc == 2 and "already holds a run" in one_error_line(err)
    assert not (run / "summary.json").exists()


@pytest.mark.slow  # two real tkc processes
def test_two_concurrent_runs_into_one_folder(tmp_path, tkc_cli):
    """Started 0.5 s apart (before: both exit 0, iterations.jsonl interleaved 0,1,0,2,1,2)."""
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("tkc")
    first = subprocess.Popen([str(exe), "run", "task=gear", "loop.max_iters=3", "hydra.run.dir=out"], cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (tmp_path / "out" / ".tkc-lock").exists() and first.poll() is None:
        pass
    second = tkc_cli(["run", "task=gear", "loop.max_iters=3", "seed=1", "hydra.run.dir=out"], cwd=tmp_path)
    out, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    if second.returncode == 2:  # refused while the first held the lock, or after its records existed
        msg = one_error_line(second.stderr)
        assert "is in use by another tkc process" in msg or "already holds a run" in msg, msg
    else:
        raise AssertionError(f"the second run was not refused: {second.returncode} {second.stderr}")
    s = summary(tmp_path / "out")
    its = [json.loads(l)["iteration"] for l in (tmp_path / "out" / "iterations.jsonl").read_text().splitlines()]
    assert its == list(range(s["iterations"])) and "seed=1" not in s["overrides"]


def test_a_sweep_into_a_locked_sweep_folder_is_refused(tmp_path, capsys):
    sweep = tmp_path / "out" / "sweep"
    holder = _holder(sweep)
    try:
        rc, out, err = tkc(["run", "-m", "task=gear", "loop.max_iters=1", "seed=0,1", f"hydra.sweep.dir={sweep}"], capsys)
        assert rc == 2
        assert one_error_line(err) == (f"the sweep folder {str(sweep)!r} is in use by another tkc process (pid "
                                       f"{holder.pid}); give a new hydra.sweep.dir or wait for it to end")
        assert {p.name for p in sweep.iterdir()} == {".tkc-lock"}  # no job ran
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow  # two sweeps
def test_a_sweep_into_a_folder_holding_a_sweep_is_refused(tmp_path, capsys):
    """Before: every job said "already holds a run" and the sweep exited 0 with the old tables."""
    sweep = tmp_path / "out" / "sweep"
    args = ["run", "-m", "task=gear", "loop.max_iters=1", "seed=0,1", f"hydra.sweep.dir={sweep}"]
    rc, out, err = tkc(args, capsys)
    assert rc == 0, err
    before = {p.name: p.read_bytes() for p in sweep.iterdir() if p.is_file() and p.name != ".tkc-lock"}
    rc, out, err = tkc(args, capsys)
    assert rc == 2
    assert one_error_line(err) == (f"the sweep folder {str(sweep)!r} already holds a sweep (results.csv, table.csv, 2 job "
                                   f"folder(s)); give a new hydra.sweep.dir or remove that folder first")
    assert {p.name: p.read_bytes() for p in sweep.iterdir() if p.name in before} == before
    assert_files_parse(sweep)


# ---- calibration files (a sensor YAML as 'tkc calibrate' writes it, used with --config-dir) -------

CALIBRATION_FILES = [
    ("calibration a string", "defaults:\n  - sim\n  - _self_\ncalibration: oops\n", "sensor.calibration"),
    ("calibration a list", "defaults:\n  - sim\n  - _self_\ncalibration: [1, 2]\n", "Cannot merge"),
    ("mm_per_px letters", "defaults:\n  - sim\n  - _self_\ncalibration:\n  mm_per_px: abc\n", "mm_per_px"),
    ("center_px one number", "defaults:\n  - sim\n  - _self_\ncalibration:\n  center_px: [1]\n", "center_px"),
    ("axes not 2x2", "defaults:\n  - sim\n  - _self_\ncalibration:\n  axes: [[1, 0]]\n", "axes"),
    ("unknown key", "defaults:\n  - sim\n  - _self_\ncalibration:\n  nosuch: 1\n", "nosuch"),
    ("not YAML", "calibration: [1,\n  x: 2\n", "is not valid YAML"),
]


@pytest.mark.parametrize("text,expected", tiered(
    [c[1:] for c in CALIBRATION_FILES], [c[0] for c in CALIBRATION_FILES], quick={"mm_per_px letters", "not YAML"}))
def test_calibration_file(tmp_path, capsys, text, expected):
    conf = tmp_path / "in" / "conf_local"
    (conf / "sensor").mkdir(parents=True)
    (conf / "sensor" / "sim_calibrated.yaml").write_text(text)
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", "--config-dir", conf, "sensor=sim_calibrated", f"hydra.run.dir={run}"], capsys)
    assert rc == 2, err
    msg = one_error_line(err)
    assert expected in msg, msg
    if "YAML" in expected:
        assert "sim_calibrated.yaml" in msg
    assert_files_parse(tmp_path / "out") if (tmp_path / "out").exists() else None


# ---- hardware tools (in the simulator) -------------------------------------------------------------

@pytest.mark.parametrize("args,expected", tiered([
    (["record", "--out", "{f}/ds", "-n", "2"], "is a file, not a folder"),
    (["record", "--out", "/proc/tkc-no-such/ds", "-n", "2"], "not writable"),
    (["record", "--out", "{new}", "-n", "abc"], "--trials"),
    (["record", "--out", "{new}", "-n", "2", "--demo", "{bad}"], "gripper_width_mm"),
    (["demo", "--out", "{f}/demo"], "is a file, not a folder"),
    (["demo", "--out", "/proc/tkc-no-such/demo"], "not writable"),
    (["calibrate", "--write", "{f}/x.yaml"], "is a file, not a folder"),
    (["calibrate", "--write", "{d}"], "is a folder"),
    (["demo", "--out", "{new}", "--keypoints", "80,60;80,60"],
     "keypoints 0 (80, 60) and 1 (80, 60) are 0.0 px apart, closer than 5 px: the rotation cannot be measured from "
     "them; give keypoints that are apart (--keypoints 'u,v;u,v', or --min-separation-px for auto)"),
    (["demo", "--out", "{new}", "--keypoints", "80,60;240,60;243,62"], "keypoints 1 (240, 60) and 2 (243, 62) are 3.6 px apart"),
], ["record-below-file", "record-proc", "record-trials", "record-bad-demo", "demo-below-file", "demo-proc",
    "calibrate-below-file", "calibrate-folder", "demo-coincident-keypoints", "demo-close-keypoints"],
    quick={"record-below-file", "record-bad-demo", "demo-proc", "calibrate-folder", "demo-coincident-keypoints"}))
def test_hardware_tools_outputs_and_inputs(tmp_path, capsys, demo, args, expected):
    (tmp_path / "f").write_text("x")
    (tmp_path / "d").mkdir()
    _edit_json(demo / "demo.json", _set("gripper_width_mm", "wide"))
    args = [a.format(f=tmp_path / "f", d=tmp_path / "d", new=tmp_path / "out" / "new", bad=demo) for a in args]
    rc, _, err = tkc(args, capsys)
    assert rc == 2, err
    assert expected in one_error_line(err)
    assert (tmp_path / "f").read_text() == "x"
    assert not (tmp_path / "out" / "new" / "demo.json").exists()  # nothing recorded
    assert_files_parse(tmp_path / "out") if (tmp_path / "out").exists() else None


def test_greyscale_images_are_used_with_one_warning(tmp_path, capsys, base):
    for name, src in (("g.png", base / "good" / "demo" / "goal.png"), ("c.png", base / "good" / "images" / "iter_000.png")):
        cv2.imwrite(str(tmp_path / name), cv2.cvtColor(cv2.imread(str(src)), cv2.COLOR_BGR2GRAY))
    rc, out, err = tkc(["match", tmp_path / "g.png", tmp_path / "c.png", "-k", "79,61", "240,61",
                        "--out", tmp_path / "m.png"], capsys)
    assert rc == 0, err
    (line,) = [s for s in err.splitlines() if s.strip()]  # once for the folder, not once per image
    assert line.startswith("tkc: warning: ") and "is greyscale" in line
    assert "dP = (" in out


# ---- honest ground truth (issue 21, item 9) ------------------------------------------------------

def _records(run: Path) -> list[dict]:
    return [json.loads(x) for x in (run / "iterations.jsonl").read_text().splitlines() if x.strip()]


def test_a_replay_sensor_with_the_simulated_robot_has_no_ground_truth(tmp_path, capsys, base):
    """Before: ``true (...) err ...`` from a simulated world the replayed frames never showed."""
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["run", "sensor=replay", f"sensor.source={base / 'good' / 'images'}", "robot=sim",
                        f"task.demo={base / 'good' / 'demo'}", "loop.max_iters=2", f"hydra.run.dir={run}"], capsys)
    assert rc == 0, err
    why = "no ground truth: sensor=replay does not observe the simulated world of robot=sim"
    assert [line for line in out.splitlines() if line.startswith("no ground truth")] == [
        why + " (its true offset is not of these images)"]  # said once
    assert "true (" not in out and "final true offset" not in out
    s = summary(run)
    assert s["ground_truth"].startswith(why)
    assert not any(k in s for k in ("initial_true_offset", "final_true_offset", "final_error_mm"))
    recs = _records(run)
    assert recs and not any("true_offset" in r or "estimate_error_mm" in r for r in recs)
    assert_files_parse(tmp_path / "out")


def test_the_simulated_sensor_observes_the_simulated_robot(base):
    """The simulator's own run keeps its truth: sensor and robot share one world."""
    from tkc.interfaces import no_truth_reason, truth_observed
    from tkc_gelsight.replay import ReplaySensor

    s = summary(base / "good")
    assert "ground_truth" not in s and "initial_true_offset" in s
    assert "true_offset" in _records(base / "good")[0]

    from tkc import app
    from tkc_testing import compose

    settings = app.settings_of(compose(["task=gear"]))
    sensor, robot = app.build_rig(settings, app.build_context(settings))
    assert truth_observed(sensor, robot) and no_truth_reason(sensor, robot) is None
    _, other_robot = app.build_rig(settings, app.build_context(settings))  # another run's world
    assert not truth_observed(sensor, other_robot)
    replay = ReplaySensor(source=str(base / "good" / "images"))
    assert not truth_observed(replay, robot)  # built by hand (no registry name): named by its class
    assert no_truth_reason(replay, robot).startswith("no ground truth: sensor=ReplaySensor does not observe")


def test_dataset_with_a_sensor_that_does_not_render_the_simulator_is_refused(tmp_path, capsys, base):
    """Before: ``"source": "sim"`` and the simulator's offsets for frames it never rendered."""
    out = tmp_path / "out" / "ds"
    rc, _, err = tkc(["dataset", out, "-n", "3", "--progress", "false", "sensor=replay",
                      f"sensor.source={base / 'good' / 'images'}"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert msg.startswith("no ground truth: sensor=replay does not observe the simulated world of robot=sim")
    assert "generate with sensor=sim" in msg and "tkc record" in msg
    assert not (out / "dataset.json").exists() and not (out / "trials.csv").exists()


@pytest.mark.parametrize("shape,expected", tiered(
    [((320, 240, 3), "holds 240x320 px images, not the 320x240 px geometry"),
     ((120, 160, 3), "holds 160x120 px images, not the 320x240 px geometry")],
    ["portrait", "smaller"], quick={"portrait"}))
def test_replay_keeps_the_frame_geometry(tmp_path, capsys, base, shape, expected):
    """Before: a 240x320 (portrait) or smaller frame was resized to 320x240, changing its mm per pixel."""
    frames = tmp_path / "in" / "frames"
    frames.mkdir(parents=True)
    cv2.imwrite(str(frames / "0.png"), np.full(shape, 90, np.uint8))
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", "sensor=replay", f"sensor.source={frames}", "robot=sim",
                      f"task.demo={base / 'good' / 'demo'}", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert msg.startswith(f"replay image '{frames / '0.png'}' {expected}") and summary(run)["error"] == msg
    assert_files_parse(tmp_path / "out")


def test_replay_output_size_must_be_the_calibrations(tmp_path, capsys, base):
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", "sensor=replay", f"sensor.source={base / 'good' / 'images'}", "robot=sim",
                      "sensor.output_size=[480,640]", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    assert one_error_line(err) == (
        "the replay sensor delivers 640x480 px images (sensor.output_size=[480, 640]) but the calibration is of "
        "320x240 px images (sensor.profile, sensor.calibration.image_size); set sensor.output_size=[240, 320] or the "
        "calibration of the recorded sensor")


# ---- the rest of issue 21, item 10 -----------------------------------------------------------------

def test_the_greyscale_warning_reaches_the_terminal(tmp_path, base):
    """It was printed while file descriptor 2 pointed to /dev/null (libpng's silencing): only a
    subprocess with a real fd 2 sees the difference."""
    import subprocess
    import sys

    cv2.imwrite(str(tmp_path / "g.png"), cv2.cvtColor(cv2.imread(str(base / "good" / "demo" / "goal.png")),
                                                     cv2.COLOR_BGR2GRAY))
    p = subprocess.run([sys.executable, "-c", "import sys; from tkc.demo import read_image; "
                        "print(read_image(sys.argv[1]).shape)", str(tmp_path / "g.png")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "(240, 320, 3)"
    (line,) = [s for s in p.stderr.splitlines() if s.strip()]
    assert line.startswith(f"tkc: warning: image '{tmp_path / 'g.png'}' is greyscale")


def test_eval_says_a_dataset_is_partial(tmp_path, capsys, dataset):
    """Before: an interrupted ``tkc dataset`` kept ``protocol.trials: 300`` with fewer rows and
    ``tkc eval`` called it ok without a word."""
    _edit_json(dataset / "dataset.json", lambda m: m["protocol"].update(trials=300))
    run = tmp_path / "out" / "run"
    rc, out, err = tkc(["eval", f"dataset={dataset}", f"hydra.run.dir={run}"], capsys)
    assert rc == 0, err
    (line,) = [s for s in err.splitlines() if s.strip()]
    assert line == (f"tkc eval: warning: the dataset '{dataset}' is partial: it holds 3 of the 300 trials of its "
                    f"protocol (its writing stopped early); the metrics are of its 3 trial(s)")
    s = summary(run)
    assert s["status"] == "ok" and s["n"] == 3 and s["dataset_trials_planned"] == 300
    assert s["dataset_partial"].startswith("it holds 3 of the 300 trials")
    _edit_json(dataset / "dataset.json", lambda m: m["protocol"].update(trials=3))  # whole: nothing said
    rc, _, err = tkc(["eval", f"dataset={dataset}", f"hydra.run.dir={tmp_path / 'out' / 'whole'}"], capsys)
    assert rc == 0 and err.strip() == "" and "dataset_partial" not in summary(tmp_path / "out" / "whole")


def test_torch_home_that_cannot_be_used_is_one_sentence(tmp_path, capsys, monkeypatch):
    """Before: an unexpected exception (exit 1) creating ``$TORCH_HOME/hub/checkpoints``."""
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "file" / "torch"))
    monkeypatch.delenv("TKC_OFFLINE", raising=False)
    run = tmp_path / "out" / "run"
    rc, _, err = tkc(["run", "descriptor=dino_vits8", f"hydra.run.dir={run}"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert msg.startswith(f"the torch hub cache folder '{tmp_path / 'file' / 'torch' / 'hub' / 'checkpoints'}' "
                          f"cannot be used (") and "set TORCH_HOME to a writable folder" in msg
    assert summary(run)["error"] == msg and not (tmp_path / "file").is_dir()


def _huge_png(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.zeros((8000, 8000, 3), np.uint8))
    return path


@pytest.mark.parametrize("where", tiered([("match",), ("replay",), ("demo",)], ["match", "replay", "demo"],
                                         quick={"match"}))
def test_an_8000x8000_image_is_refused_with_the_size_limit(tmp_path, capsys, base, where):
    """Before: an allocation failure. Images enter through files (tkc match, tkc shape, a
    demonstration, a dataset) and sensors (replay, cameras): each is checked once read."""
    from tkc.images import MAX_SIDE_PX

    big = _huge_png(tmp_path / "in" / "frames" / "big.png")
    run = tmp_path / "out" / "run"
    if where == "match":
        args = ["match", big, base / "good" / "images" / "iter_000.png", "-k", "79,61", "240,61",
                "--out", tmp_path / "out" / "m.png"]
        name = f"image '{big}'"
    elif where == "replay":
        args = ["run", "sensor=replay", f"sensor.source={big.parent}", "robot=sim",
                f"task.demo={base / 'good' / 'demo'}", f"hydra.run.dir={run}"]
        name = f"replay image '{big}'"
    else:
        demo = tmp_path / "in" / "demo"
        shutil.copytree(base / "good" / "demo", demo)
        shutil.copy(big, demo / "goal.png")
        args = ["run", f"task.demo={demo}", f"hydra.run.dir={run}"]
        name = f"image '{demo / 'goal.png'}'"
    rc, _, err = tkc(args, capsys)
    assert rc == 2
    assert one_error_line(err) == (
        f"{name} is 8000x8000 px, larger than the {MAX_SIDE_PX} px a side tkc takes (a tactile image is a few hundred "
        f"pixels, e.g. a GelSight Mini's 320x240); give the sensor's image, or crop and resize it to the sensor's size "
        f"first")


@pytest.mark.parametrize("content,expected", tiered(
    [(b"1 2 3\n", "is not a NumPy .npy file (it lacks the .npy header: a text file or another format)"),
     ("complex", "holds complex128 values, not numbers"),
     ("object", "is not a readable numeric .npy array (it holds Python objects, which tkc never loads)")],
    ["text", "complex", "object"], quick={"text", "complex"}))
def test_a_npy_that_is_not_a_numeric_array_is_one_sentence(tmp_path, capsys, content, expected):
    """Before: a text .npy suggested ``allow_pickle``; a complex one gave a ComplexWarning line."""
    p = tmp_path / "in" / "part.npy"
    p.parent.mkdir()
    if content == "complex":
        np.save(p, np.ones((20, 20), np.complex128))
    elif content == "object":
        np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    else:
        p.write_bytes(content)
    for args, what in ((["task=heightmap", f"task.object.path={p}", "task.object.mm_per_px=0.05"], "height map"),
                       ([f"sensor.background={p}"], "sim background")):
        run = tmp_path / "out" / what.replace(" ", "_")
        rc, _, err = tkc(["run", *args, f"hydra.run.dir={run}"], capsys)
        assert rc == 2
        msg = one_error_line(err)  # one line: no ComplexWarning before it
        assert msg.startswith(f"{what} '{p}' {expected}") and "allow_pickle" not in msg


@pytest.mark.parametrize("kind", ["png", "npy"])
def test_a_height_map_larger_than_the_size_limit_is_one_sentence(tmp_path, kind):
    """A task object given as a height map (an image or a .npy) is size-limited like every image
    (a .npy by its header, before its values are read)."""
    from tkc.images import MAX_SIDE_PX

    p = tmp_path / "in" / f"part.{kind}"
    p.parent.mkdir()
    arr = np.zeros((MAX_SIDE_PX + 1, 3), np.uint8)
    np.save(p, arr) if kind == "npy" else cv2.imwrite(str(p), arr)
    from tkc.errors import InputError
    from tkc_sim.objects import HeightMap

    with pytest.raises(InputError) as e:  # the CLI prints it as one line, exit 2 (the .npy cases above)
        HeightMap(path=str(p))
    assert str(e.value).startswith(f"height map '{p}' is 3x{MAX_SIDE_PX + 1} px, larger than the {MAX_SIDE_PX} px a "
                                   f"side tkc takes") and "\n" not in str(e.value)
    HeightMap(array=np.zeros((MAX_SIDE_PX, 3)))  # at the limit: taken


def test_task_object_null_does_not_say_use_task_gear(tmp_path, capsys):
    rc, _, err = tkc(["run", "task=gear", "task.object=null", f"hydra.run.dir={tmp_path / 'run'}"], capsys)
    assert rc == 2
    msg = one_error_line(err)
    assert msg.startswith("task 'gear' has no simulator object (task.object is null)") and "use task=gear" not in msg
    assert "drop a task.object=null override" in msg


def test_nan_heatmaps_and_long_labels_give_no_warning_line(tmp_path):
    """Before: ``RuntimeWarning: invalid value encountered in cast`` drawing the heatmaps of a
    descriptor's NaN (tkc eval, tkc match), and matplotlib's ``Tight layout not applied`` for long
    configuration labels (tkc report's errors.png)."""
    import warnings

    from tkc.types import Matches
    from tkc.viz import error_distribution_plot, heatmap_figure

    cur = np.full((24, 32, 3), 100, np.uint8)
    hm = np.random.default_rng(0).random((2, 6, 8)).astype(np.float32)
    hm[0, 1:3, 1:3] = np.nan
    hm[1] = np.nan
    m = Matches(np.zeros((2, 2)), np.full((2, 2), 5.0), np.zeros(2), heatmaps=hm)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = heatmap_figure(cur, m)
        error_distribution_plot({f"config {i} " + "x" * 150: [0.1, 0.2] for i in range(3)}, tmp_path / "e.png")
    assert fig.shape == (24, 64, 3) and fig.dtype == np.uint8 and (tmp_path / "e.png").stat().st_size > 0
