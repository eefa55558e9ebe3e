"""tkc.records: the typed records of a run folder and an eval job (round trips, the vocabulary, the
one error-summary constructor), reading run folders written before the types existed, and
damaged records left out of ``tkc report`` with one warning each."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tkc.errors import ConfigError, Interrupted
from tkc.records import (VERSION, Action, EvalSummary, IterationRecord, Kind, Outcome, RecordError, RunSummary,
                         Status, TrialRecord, failure, read_iterations, read_summary, read_trials, summary_from_json)
from tkc.testing import assert_says
from tkc.types import ESTIMATE_KINDS

#: a run folder written by main's code before the types (tkc run task=gear, 3dc0057): records,
#: summary and config, without its images
MAIN_RUN = Path(__file__).parent / "records_data" / "main_gear_run"


def _lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def _without_format(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("format", "version")}


# ---- round trips ------------------------------------------------------------------------------------

ITERATION = {"iteration": 3, "kind": "partial", "goal_uv": [[1.0, 2.0]], "current_uv": [[3.5, 4.0]], "scores": [0.9],
             "valid": [True], "used": [True], "inliers": None, "partial": True, "theta_free": False,
             "displacement": {"x_mm": 1.0, "z_mm": -2.0, "theta_deg": 0.5}, "command": {"x_mm": -1.0, "z_mm": 2.0, "theta_deg": -0.5},
             "residual_mm": None, "confident": True, "reason": "only 8% in view", "contact": {"ncc": 0.9},
             "timings_s": {"describe": 0.01}, "image": "images/iter_003.png", "matches_figure": "matches/iter_003.png",
             "true_offset": {"x_mm": 1.1, "z_mm": -2.0, "theta_deg": 0.4}, "estimate_error_mm": 0.1,
             "estimate_error_deg": 0.1, "background": "fresh", "action": "shift",
             "command_sent": {"x_mm": -1.0, "z_mm": 2.0, "theta_deg": -0.5},
             "grip_force_n": 0.4}  # a key this tkc does not know (a newer one's, a plugin's): kept
RUN = {"status": "converged", "success": True, "converged": True, "iterations": 2, "choices": {"task": "gear"},
       "overrides": ["task=gear"], "output_dir": "runs/x", "field": {"field": "contact"}, "theta_free": True,
       "theta": "free", "reason": "symmetric", "initial_true_offset": {"x_mm": 1.0}, "initial_error_mm": 1.0,
       "last_estimate": {"x_mm": 0.0}, "final_true_offset": {"x_mm": 0.01}, "final_error_mm": 0.01,
       "final_error_deg": 0.2, "total_motion": {"x_mm": -1.0}, "wall_s": 3.2, "plugins": {"descriptor": "tkc 0.1"}}
EVAL = {"kind": "eval", "status": "ok", "choices": {"descriptor": "sift"}, "overrides": [], "dataset": "ds",
        "dataset_task": "gear", "dataset_source": "sim", "renderer": {"sensor": "sim", "options": {"noise_std": 0.9}}, "n": 3, "d_error_mm": 0.5,
        "d_error_std_mm": 0.1, "median_mm": 0.4, "p95_mm": 0.9, "max_mm": 1.0, "angle_error_deg": 0.3,
        "angle_error_std_deg": 0.1, "gross_failure_rate": 0.0, "gross_mm": 2.0, "mean_abs_x_mm": 0.3,
        "confident_rate": 1.0, "visible_rate": 1.0, "d_error_visible_mm": 0.5, "describe_ms": 3.0, "match_ms": 1.0,
        "cache": "miss", "figures": ["figures/trial_000000_matches.png"], "wall_s": 2.0}


@pytest.mark.parametrize("cls, obj", [(IterationRecord, ITERATION), (RunSummary, RUN), (EvalSummary, EVAL)],
                         ids=["iteration", "run", "eval"])
def test_to_json_from_json_round_trip(cls, obj):
    rec = cls.from_json(obj)
    out = rec.to_json()
    assert out["format"] == cls.FORMAT and out["version"] == VERSION
    assert _without_format(out) == obj  # the same keys and values as read (unknown ones kept)
    assert cls.from_json(out) == rec
    assert cls.from_json(json.loads(json.dumps(out))) == rec  # through JSON text


def test_typed_fields_hold_the_vocabulary():
    rec = IterationRecord.from_json(ITERATION)
    assert rec.kind is Kind.PARTIAL and rec.action is Action.SHIFT and rec.extra == {"grip_force_n": 0.4}
    assert rec.dp_norm_mm == pytest.approx(5 ** 0.5) and rec.kept() == (1, 1)
    assert RunSummary.from_json(RUN).status is Status.CONVERGED
    assert isinstance(summary_from_json(EVAL), EvalSummary) and isinstance(summary_from_json(RUN), RunSummary)


def test_trial_record_round_trips_through_its_csv_row(tmp_path):
    row = {"trial": "7", "image": "images/7.png", "true_x_mm": "1.5", "true_z_mm": "0", "true_theta_deg": "-2",
           "x_mm": "1.4", "z_mm": "0.1", "theta_deg": "-1.9", "error_mm": "0.141", "error_deg": "0.1", "visible": "True",
           "residual_mm": "", "used": "10", "inliers": "8", "confident": "True", "kind": "full", "min_score": "0.8",
           "scores": "[0.8]", "current_uv": "[[1.0, 2.0]]"}
    t = TrialRecord.from_row(row)
    assert t.trial == 7 and t.x_mm == 1.4 and t.residual_mm is None and t.visible is True and t.kind is Kind.FULL
    assert TrialRecord.from_row({k: str(v) for k, v in t.to_row().items()}) == t
    assert TrialRecord.from_json(t.to_json()) == t
    (tmp_path / "predictions.csv").write_text(",".join(row) + "\n" + ",".join(f'"{v}"' for v in row.values()) + "\n"
                                              + "8,x,abc\n")
    warned = []
    assert read_trials(tmp_path / "predictions.csv", warn=warned.append) == [t]
    assert warned == [f"left out line 3 of {str(tmp_path / 'predictions.csv')!r}: true_x_mm must be a number, got 'abc'"]


def test_one_vocabulary():
    assert tuple(k.value for k in ESTIMATE_KINDS) == ("full", "partial", "ambiguous", "refused")
    assert {o: o.action for o in Outcome} == {Outcome.CONVERGED: Action.STOP, Outcome.SHIFT: Action.SHIFT,
                                              Outcome.AMBIGUOUS: Action.AMBIGUOUS, Outcome.REFUSED: Action.REFUSED,
                                              Outcome.BOUND: Action.REFUSED}
    assert Outcome.BOUND.status is Status.REFUSED and Outcome.SHIFT.status is None
    assert json.dumps({"kind": Kind.FULL}) == '{"kind": "full"}'  # a StrEnum is written as its word


def test_one_constructor_for_every_error_summary():
    s = failure(ConfigError("loop.tau_mm must be > 0, got -1"), choices={"task": "gear"}, overrides=["x=1"], extra_key=1)
    assert _without_format(s.to_json()) == {"status": "error", "success": False, "error": "loop.tau_mm must be > 0, got -1",
                                            "error_type": "ConfigError", "choices": {"task": "gear"},
                                            "overrides": ["x=1"], "extra_key": 1}
    e = failure(Interrupted.of(KeyboardInterrupt(), " during iteration 1"), eval_job=True)
    assert isinstance(e, EvalSummary) and e.status is Status.INTERRUPTED and e.signal == "SIGINT" and e.kind == "eval"
    assert failure("boom", error_type="DiskFull").error_type == "DiskFull"


# ---- damaged values ---------------------------------------------------------------------------------

@pytest.mark.parametrize("obj, facts", [
    ({"displacement": {"x_mm": "1.0"}}, dict(key="displacement.x_mm", value="1.0", allowed="a number")),
    ({"kind": "coarse"}, dict(key="kind", value="coarse", allowed="one of full, partial, ambiguous, refused")),
    ({"scores": "x"}, dict(key="scores", value="x", allowed="a list of numbers")),
    ({"goal_uv": [[1, 2, 3]]}, dict(key="goal_uv[0]", allowed="a [u, v] point")),
    ({"iteration": True}, dict(key="iteration", value="True", allowed="an integer")),
    ([1, 2], dict(value=[1, 2], says="a JSON list [1, 2], not an object")),
    ({"format": "tkc-run"}, dict(key="format", value="tkc-run", allowed="'tkc-iteration'")),
    ({"version": VERSION + 1}, dict(value=f"version {VERSION + 1}", says=[f"this one reads up to {VERSION})", "upgrade tkc"])),
])
def test_a_damaged_value_is_named(obj, facts):
    with pytest.raises(RecordError) as e:
        IterationRecord.from_json(obj)
    assert_says(e, **facts)


@pytest.mark.parametrize("obj, facts", [({"choices": "x"}, dict(key="choices", value="x", allowed="an object")),
                                        ({"status": 3}, dict(key="status", value=3, allowed="one of converged")),
                                        ({"overrides": [1]}, dict(key="overrides", allowed="a list of strings")),
                                        ({"choices": {"task": ["a"]}}, dict(key="choices.task", allowed="a string"))])
def test_a_damaged_summary_is_named(obj, facts):
    with pytest.raises(RecordError) as e:
        summary_from_json(obj)
    assert_says(e, **facts)


# ---- old run folders ---------------------------------------------------------------------------------

def test_a_run_folder_written_before_the_types_reads_back():
    lines = _lines(MAIN_RUN / "iterations.jsonl")
    recs = read_iterations(MAIN_RUN / "iterations.jsonl", warn=pytest.fail)
    assert len(recs) == len(lines) == 2
    assert [r.action for r in recs] == [Action.SHIFT, Action.STOP] and all(r.kind is Kind.FULL for r in recs)
    assert all(r.extra == {} for r in recs)  # every key main writes is a typed field
    assert [_without_format(r.to_json()) for r in recs] == lines  # the same keys and values
    s = read_summary(MAIN_RUN / "summary.json", warn=pytest.fail)
    assert isinstance(s, RunSummary) and s.status is Status.CONVERGED and s.success and s.iterations == 2
    assert s.choices["task"] == "gear" and s.final_error_mm == pytest.approx(0.098)
    assert _without_format(s.to_json()) == json.loads((MAIN_RUN / "summary.json").read_text())


def test_tkc_report_renders_an_old_run_and_an_old_sweep(tmp_path, capsys):
    from tkc.eval.table import job_rows
    from tkc.report_html import render

    run = tmp_path / "run"
    shutil.copytree(MAIN_RUN, run)
    text = render(run)
    assert text.count('class="card" id="iter-') == 2 and "tkc run: gear — converged" in text
    assert capsys.readouterr().err == ""
    sweep = tmp_path / "sweep"
    for j in ("0", "1"):
        shutil.copytree(MAIN_RUN, sweep / j)
    rows = job_rows([sweep])
    assert [(r["job"], r["status"], r["seed"], r["task"]) for r in rows] == [("0", "converged", "0", "gear"),
                                                                             ("1", "converged", "0", "gear")]
    assert render(sweep).count('class="card" id="job-') == 2


def test_a_new_run_writes_the_keys_an_old_one_has_plus_format_and_version(tmp_path):
    from fault_helpers import run_tkc_inprocess

    rc, _, err = run_tkc_inprocess(["run", "task=gear", "seed=0", f"hydra.run.dir={tmp_path / 'run'}"])
    assert rc == 0, err
    old, new = _lines(MAIN_RUN / "iterations.jsonl"), _lines(tmp_path / "run" / "iterations.jsonl")
    shape = ["press_depth_mm", "contact_area_mm2", "tilt_x_deg", "tilt_z_deg", "true_press_depth_mm", "true_tilt_x_deg",
             "true_tilt_z_deg"]  # added since (the gel's shape): typed optional fields, before the action
    for n, o in zip(new, old):
        assert [k for k in n if k not in shape] == ["format", "version", *o]  # the same keys, in the same order
        assert list(n).index("press_depth_mm") == list(n).index("action") - len(shape)
    assert all(IterationRecord.from_json(r).extra == {} for r in new)  # every key is a typed field
    assert [(r["format"], r["version"]) for r in new] == [("tkc-iteration", VERSION)] * 2
    old_s = json.loads((MAIN_RUN / "summary.json").read_text())
    new_s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert set(new_s) - set(old_s) <= {"format", "version", "plugins", "demo_contact"} and new_s["format"] == "tkc-run"
    assert set(old_s) <= set(new_s)
    for k in ("status", "success", "iterations", "initial_true_offset"):
        assert new_s[k] == old_s[k], k  # the same outcome as the stored run's code
    for k in ("final_true_offset", "total_motion"):  # the refinement changed since (cached aligner): within 0.01
        assert new_s[k].keys() == old_s[k].keys() and all(abs(new_s[k][a] - old_s[k][a]) < 0.01 for a in old_s[k]), k


# ---- damaged records in tkc report ----------------------------------------------------------------

def test_tkc_report_leaves_out_damaged_records_with_one_warning_each(tmp_path, capsys):
    from tkc.report_html import render

    run = tmp_path / "run"
    shutil.copytree(MAIN_RUN, run)
    good = (MAIN_RUN / "iterations.jsonl").read_text().splitlines()
    bad = json.loads(good[0])
    bad["displacement"]["x_mm"] = "abc"
    log = run / "iterations.jsonl"
    log.write_text("\n".join([json.dumps(bad), "[1, 2, 3]", good[1], '{"iteration": 2, "kind": "fu']) + "\n")
    s = json.loads((MAIN_RUN / "summary.json").read_text())
    s["choices"] = "x"
    (run / "summary.json").write_text(json.dumps(s))
    capsys.readouterr()
    text = render(run)
    assert text.count('class="card" id="iter-') == 1 and 'id="iter-1"' in text  # the readable record
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"tkc report: warning: left out {str(run / 'summary.json')!r}: a damaged record (choices must be an object, "
        f"got 'x')",
        f"tkc report: warning: left out line 1 of {str(log)!r}: a damaged record (displacement.x_mm must be a number, "
        f"got 'abc')",
        f"tkc report: warning: left out line 2 of {str(log)!r}: a damaged record (a JSON list [1, 2, 3], not an "
        f"object)",
        f"tkc report: warning: left out line 4 of {str(log)!r}: not valid JSON (Unterminated string starting at); "
        f"the run was killed mid-line or the file damaged",
    ]


def test_a_warning_about_a_key_with_control_characters_stays_one_line(tmp_path):
    """Found by the fuzz test: a key ``"\\r"`` inside ``command`` split the warning in two lines."""
    from tkc.records import read_iterations

    good = json.loads((MAIN_RUN / "iterations.jsonl").read_text().splitlines()[0])
    good["command"] = {"\r\n": False}
    log = tmp_path / "iterations.jsonl"
    log.write_text(json.dumps(good) + "\n")
    warnings: list[str] = []
    assert read_iterations(log, warnings.append) == []
    assert len(warnings) == 1 and "\n" not in warnings[0] and "\r" not in warnings[0]
    assert "command.\\r\\n must be a number, got False" in warnings[0]


def test_a_damaged_summary_in_a_sweep_is_left_out_and_named(tmp_path, capsys):
    from tkc.eval.table import job_rows, skipped_jobs
    from tkc.report_html import render

    for j in ("0", "1"):
        shutil.copytree(MAIN_RUN, tmp_path / j)
    (tmp_path / "1" / "iterations.jsonl").unlink()
    (tmp_path / "1" / "summary.json").write_text(json.dumps({**RUN, "choices": "x"}))
    assert [r["job"] for r in job_rows([tmp_path])] == ["0"]
    assert skipped_jobs([tmp_path]) == [(str(tmp_path / "1" / "summary.json"),
                                         "a damaged summary (choices must be an object, got 'x')")]
    capsys.readouterr()
    text = render(tmp_path)
    assert text.count('class="card" id="job-') == 1
    assert "left out" in capsys.readouterr().err


def test_the_report_escapes_what_the_records_say(tmp_path):
    from tkc.report_html import render

    run = tmp_path / "run"
    shutil.copytree(MAIN_RUN, run)
    s = json.loads((MAIN_RUN / "summary.json").read_text())
    s["choices"]["task"] = "<script>alert(1)</script>"
    s["overrides"] = ['task="><img src=x onerror=alert(2)>']
    (run / "summary.json").write_text(json.dumps(s))
    recs = _lines(MAIN_RUN / "iterations.jsonl")
    recs[0]["reason"] = "<b>bold</b>"
    recs[0]["action"] = "refused"
    (run / "iterations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    text = render(run)
    assert "<script>alert" not in text and "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "<img src=x" not in text and "&lt;img src=x onerror=alert(2)&gt;" in text
    assert "<b>bold</b>" not in text and "&lt;b&gt;bold&lt;/b&gt;" in text
    assert text.count("<script>") == 1  # only the report's own sorting script


def test_numpy_scalars_are_numbers_as_the_writer_accepts_them():
    """A plugin's timing or count as a numpy scalar is recorded (json_text writes it), not refused."""
    import numpy as np

    from tkc.fsutil import json_text

    rec = IterationRecord.from_json({"iteration": np.int64(2), "timings_s": {"describe": np.float32(0.25)},
                                     "partial": np.bool_(False), "residual_mm": np.float64("nan")})
    assert json.loads(json_text(rec.to_json()))["timings_s"] == {"describe": 0.25}
    with pytest.raises(RecordError) as e:
        IterationRecord.from_json({"partial": np.float32(1)})
    assert_says(e, key="partial", value=1.0, allowed="true or false")
