"""Property-based fuzzing (hypothesis) of tkc's input files and overrides: whatever a
demo.json, dataset.json, trials.csv or an override holds, tkc either accepts it or raises a
TkcError with one line (never another exception, never a traceback), and a command leaves only
files that parse."""
from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tkc.demo import Demonstration
from tkc.errors import TkcError
from tkc.eval.dataset import read_dataset

json_scalars = st.none() | st.booleans() | st.integers(-10**6, 10**6) | \
    st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
json_values = st.recursive(json_scalars, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
                           max_leaves=12)

GOOD_DEMO = {"format": "tkc-demo", "version": 1, "task": "gear", "keypoints_uv": [[79.0, 61.0], [240.0, 61.0]],
             "gripper_width_mm": 30.0,
             "calibration": {"mm_per_px": [0.0634, 0.0634], "center_px": [159.5, 119.5], "axes": [[1, 0], [0, -1]],
                             "image_size": [240, 320]},
             "image": "goal.png", "background": "background.png", "source": "sim", "created": "2026-01-01T00:00:00"}

settings.register_profile("tkc", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("tkc")


def _mutated(base: dict):
    """A JSON document derived from ``base``: fields replaced by arbitrary JSON, deleted or added,
    or the whole document replaced."""
    keys = st.sampled_from(sorted(base))
    edit = st.one_of(
        st.tuples(st.just("set"), keys, json_values),
        st.tuples(st.just("del"), keys, st.none()),
        st.tuples(st.just("add"), st.text(max_size=8), json_values),
    )

    def apply(edits):
        d = json.loads(json.dumps(base))
        for op, k, v in edits:
            if op == "del":
                d.pop(k, None)
            else:
                d[k] = v
        return d

    return st.one_of(st.lists(edit, min_size=1, max_size=4).map(apply), json_values)


def _write_demo_folder(root: Path) -> Path:
    d = root / "demo"
    d.mkdir(parents=True)
    img = np.zeros((240, 320, 3), np.uint8)
    img[50:70, 70:90] = 200
    cv2.imwrite(str(d / "goal.png"), img)
    cv2.imwrite(str(d / "background.png"), np.zeros_like(img))
    return d


def _one_line(e: BaseException) -> None:
    msg = str(e)
    assert msg and "\n" not in msg and "Traceback" not in msg, msg


def _dump(doc) -> str:
    return json.dumps(doc, allow_nan=True)


@pytest.mark.slow  # property-based: many examples
@given(doc=_mutated(GOOD_DEMO))
@settings(max_examples=300)
def test_demo_json_loads_or_says_why_in_one_line(doc):
    with tempfile.TemporaryDirectory() as t:
        d = _write_demo_folder(Path(t))
        (d / "demo.json").write_text(_dump(doc))
        try:
            demo = Demonstration.load(d)
        except TkcError as e:
            _one_line(e)
            return
        assert demo.image.shape == (240, 320, 3)
        assert demo.keypoints_uv.ndim == 2 and demo.keypoints_uv.shape[1] == 2
        assert math.isfinite(demo.gripper_width_mm) and demo.gripper_width_mm >= 0


@pytest.mark.slow  # property-based: many examples
@given(text=st.text(max_size=200) | st.binary(max_size=200))
@settings(max_examples=150)
def test_demo_json_of_arbitrary_bytes(text):
    with tempfile.TemporaryDirectory() as t:
        d = _write_demo_folder(Path(t))
        (d / "demo.json").write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(TkcError) as e:
            Demonstration.load(d)
        _one_line(e.value)


GOOD_DATASET = {"format": "tkc-dataset", "version": 1, "task": "gear", "source": "sim", "created": "2026-01-01"}


def _write_dataset(root: Path) -> Path:
    ds = root / "ds"
    d = _write_demo_folder(ds)
    (d / "demo.json").write_text(json.dumps(GOOD_DEMO))
    (ds / "images").mkdir()
    cv2.imwrite(str(ds / "images" / "000000.png"), np.zeros((240, 320, 3), np.uint8))
    (ds / "dataset.json").write_text(json.dumps(GOOD_DATASET))
    (ds / "trials.csv").write_text("trial,image,x_mm,z_mm,theta_deg\n0,images/000000.png,1.0,2.0,0.0\n")
    return ds


@pytest.mark.slow  # property-based: many examples
@given(doc=_mutated(GOOD_DATASET))
@settings(max_examples=200)
def test_dataset_json_reads_or_says_why_in_one_line(doc):
    with tempfile.TemporaryDirectory() as t:
        ds = _write_dataset(Path(t))
        (ds / "dataset.json").write_text(_dump(doc))
        try:
            r = read_dataset(ds)
        except TkcError as e:
            _one_line(e)
            return
        assert len(r) == 1


cell = st.one_of(st.sampled_from(["0", "1", "-2.5", "images/000000.png", "", "nan", "inf", "1e400", "abc", '"',
                                  "images/none.png", "1.5", " 3 "]), st.text(max_size=6))
row = st.lists(cell, min_size=0, max_size=7).map(lambda cs: ",".join(cs))


@pytest.mark.slow  # property-based: many examples
@given(header=st.sampled_from(["trial,image,x_mm,z_mm,theta_deg", "trial,image,x_mm", "", "image,trial,theta_deg,z_mm,x_mm"])
       | st.text(max_size=30),
       rows=st.lists(row, max_size=5))
@settings(max_examples=300)
def test_trials_csv_reads_or_says_why_in_one_line(header, rows):
    with tempfile.TemporaryDirectory() as t:
        ds = _write_dataset(Path(t))
        (ds / "trials.csv").write_text("\n".join([header, *rows]) + "\n")
        try:
            r = read_dataset(ds)
        except TkcError as e:
            _one_line(e)
            return
        truth = r.truth()
        assert np.isfinite(truth).all()
        assert len({tr.trial for tr in r.trials}) == len(r)


key = st.sampled_from(["seed", "task", "descriptor", "solver", "loop.tau_mm", "loop.max_iters", "loop.nosuch",
                       "safety.max_step_mm", "task.keypoints_uv", "+extra", "++seed", "~seed", "", "nosuch",
                       "descriptor.stride", "hydra.run.dir"])
value = st.one_of(st.sampled_from(["3", "-1", "abc", "null", "[1,2", "[[1,2],[3,4]]", "{a:1}", "1,2", "gear", "''",
                                   "${oc.env:NOPE}", "${nosuch}", "range(3)", "choice(a,b)", "=", "\\"]),
                  st.text(max_size=10))
override = st.one_of(st.tuples(key, value).map(lambda kv: f"{kv[0]}={kv[1]}"), st.text(max_size=15))


@pytest.mark.slow
@given(ov=override)
@settings(max_examples=80)
def test_an_override_composes_or_says_why_in_one_line(ov):
    """``compose`` is what tkc match / dataset use; tkc run gets the same sentences (jobguard)."""
    from tkc.app import compose

    try:
        cfg = compose("config", [ov])
    except TkcError as e:
        _one_line(e)
        return
    assert isinstance(cfg, dict) and "task" in cfg


@pytest.mark.slow
@given(doc=_mutated(GOOD_DEMO))
@settings(max_examples=25)
def test_tkc_run_on_a_fuzzed_demo_prints_one_line_and_leaves_parseable_files(doc):
    from fault_helpers import assert_files_parse, run_tkc_inprocess

    with tempfile.TemporaryDirectory() as t:
        d = _write_demo_folder(Path(t) / "in")
        (d / "demo.json").write_text(_dump(doc))
        out = Path(t) / "out"
        rc, _, err = run_tkc_inprocess(["run", f"task.demo={d}", "loop.max_iters=1", f"hydra.run.dir={out / 'run'}"])
        assert "Traceback" not in err
        if rc != 0:
            lines = [s for s in err.splitlines() if s.strip()]
            assert len(lines) == 1 and lines[0].startswith("tkc: error: "), err
            s = json.loads((out / "run" / "summary.json").read_text())
            assert s["status"] == "error" and s["error"] == lines[0][len("tkc: error: "):]
        assert_files_parse(out)


# ---- records read by tkc report (iterations.jsonl lines, summary.json): left out, never a crash ------

MAIN_RUN = Path(__file__).parent / "records_data" / "main_gear_run"  # a run folder written by main's code
GOOD_RECORD = json.loads((MAIN_RUN / "iterations.jsonl").read_text().splitlines()[0])
GOOD_SUMMARY = json.loads((MAIN_RUN / "summary.json").read_text())


def _run_folder(root: Path, lines: list[str], summary: str) -> Path:
    run = root / "run"
    run.mkdir(parents=True)
    (run / "iterations.jsonl").write_text("".join(line + "\n" for line in lines))
    (run / "summary.json").write_text(summary)
    shutil.copy(MAIN_RUN / "config.yaml", run / "config.yaml")
    return run


@pytest.mark.slow  # property-based: many examples
@given(records=st.lists(_mutated(GOOD_RECORD), min_size=1, max_size=3), summary=_mutated(GOOD_SUMMARY))
@settings(max_examples=100)
def test_tkc_report_renders_whatever_the_records_hold(records, summary):
    """A damaged record or summary is left out with one warning naming its file (and line); the
    readable ones render; never an exception."""
    from tkc.records import IterationRecord, RecordError, summary_from_json
    from tkc.report_html import render

    def readable(parse, doc) -> bool:
        try:
            parse(json.loads(_dump(doc)))
            return True
        except (RecordError, ValueError):
            return False

    with tempfile.TemporaryDirectory() as t:
        run = _run_folder(Path(t), [_dump(r) for r in records], _dump(summary))
        with contextlib.redirect_stderr(io.StringIO()) as stderr:
            text = render(run)
        err = stderr.getvalue().splitlines()
        good = [readable(IterationRecord.from_json, r) for r in records]
        assert text.count('class="card" id="iter-') == sum(good)
        damaged = [f"left out line {n} of {str(run / 'iterations.jsonl')!r}: " for n, ok in enumerate(good, 1) if not ok]
        if not readable(summary_from_json, summary):
            damaged.insert(0, f"left out {str(run / 'summary.json')!r}: ")
        assert len(err) == len(damaged) and all(e.startswith("tkc report: warning: " + d) for e, d in zip(err, damaged)), err


@pytest.mark.slow  # property-based: many examples
@given(text=st.text(max_size=200) | st.binary(max_size=200))
@settings(max_examples=50)
def test_tkc_report_renders_records_of_arbitrary_bytes(text):
    from tkc.report_html import render

    with tempfile.TemporaryDirectory() as t:
        run = _run_folder(Path(t), [json.dumps(GOOD_RECORD)], json.dumps(GOOD_SUMMARY))
        log = run / "iterations.jsonl"
        log.write_bytes(log.read_bytes() + (text if isinstance(text, bytes) else text.encode()))
        (run / "summary.json").write_bytes(text if isinstance(text, bytes) else text.encode())
        assert render(run).count('class="card" id="iter-') >= 1  # the first, whole line always renders


# ---- plugin stages returning arbitrary numbers (NaN, inf, huge): finite or nothing ---------------

_PIPE: dict = {}


def _keypoint_pipeline():
    """A no-contact pipeline on the gear with one current image and its real matches (built once)."""
    if not _PIPE:
        from tkc_testing import gear_pipeline

        pipe, image = gear_pipeline(["pipeline.contact=false", "robot.fixed_offset={x_mm: 1.0, z_mm: -0.5, theta_deg: 1.0}"])
        _PIPE.update(pipe=pipe, image=image, matches=pipe.match(image), solver=pipe.solver)
    return _PIPE


any_float = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([math.nan, math.inf, -math.inf, 1e308])


@given(pose=st.tuples(any_float, any_float, any_float), rms=any_float,
       uv=st.lists(st.tuples(st.integers(0, 9), any_float), max_size=3), invalid=st.lists(st.integers(0, 9), max_size=3))
@settings(max_examples=150)
def test_a_stage_returning_any_numbers_never_gives_a_non_finite_command(pose, rms, uv, invalid):
    """Whatever a solver and a correspondence return, the estimate's command is finite (or the
    step is refused with the stage named), its record is standard JSON, and the loop's bound check
    never lets a non-finite step through."""
    from fault_helpers import strict_json

    from tkc.errors import SafetyError
    from tkc.fsutil import json_text
    from tkc.loop import check_bounds
    from tkc.settings import LoopSettings
    from tkc.types import Matches, Pose2D, SolverResult

    ctx = _keypoint_pipeline()
    pipe, m0 = ctx["pipe"], ctx["matches"]

    class Any:
        name, min_points = "fuzz", 2

        def solve(self, g, c, s):
            return SolverResult(Pose2D(*pose), rms, None)

    cur = np.array(m0.current_uv, float)
    valid = m0.valid_mask.copy()
    for i, v in uv:
        cur[i % len(cur), i % 2] = v
    for i in invalid:
        valid[i % len(valid)] = False
    pipe.solver = Any()
    try:
        est = pipe.estimate(ctx["image"], matches=Matches(m0.goal_uv, cur, m0.scores, None, valid))
    except TkcError as e:
        assert "\n" not in str(e)
        return
    finally:
        pipe.solver = ctx["solver"]
    c = est.command
    assert all(math.isfinite(v) for v in (c.x_mm, c.z_mm, c.theta_deg)), est
    if not all(math.isfinite(v) for v in pose) and est.kind != "refused":
        raise AssertionError(f"a non-finite pose {pose} was not refused: {est.kind}")
    strict_json(json_text(est.record()))
    try:
        check_bounds(c, Pose2D(), LoopSettings())
    except SafetyError as e:
        assert "\n" not in str(e)


@given(value=any_float)
@settings(max_examples=200)
def test_a_float_option_is_finite_or_refused_in_one_line(value):
    from tkc.errors import ConfigError
    from tkc.pipeline import PipelineSettings
    from tkc.settings import LoopConfig, SafetyConfig, validate_node

    for schema, key in ((LoopConfig, "tau_mm"), (SafetyConfig, "max_step_mm"), (PipelineSettings, "max_shift_mm"),
                        (PipelineSettings, "theta_step_deg")):
        try:
            out = getattr(validate_node(schema, {key: value}, "n"), key)
        except ConfigError as e:
            assert "\n" not in str(e) and str(e).startswith(f"n.{key} must be ")
            continue
        assert math.isfinite(out) and out > 0
