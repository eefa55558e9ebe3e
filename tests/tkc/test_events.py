"""The loop's event stream (tkc.events): what a run sends to its observers, and that a failing
observer cannot stop a run."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from events_testing import Broken, Recorder
from tkc_testing import compose
from tkc.testing import assert_says

from tkc import events as ev
from tkc import loop
from tkc.errors import ConfigError, SafetyError
from tkc.records import Action, EvalSummary, IterationRecord, Outcome, RunSummary, Status


@pytest.fixture(autouse=True)
def _reset():
    Recorder.events.clear()
    Recorder.closed = 0
    Broken.calls = 0


def _cfg(overrides, observers):
    cfg = compose(overrides)
    cfg["viz"] = {"observers": observers}
    return cfg


def _kinds():
    return [e.kind for e in Recorder.events]


def test_viz_defaults_to_no_observer_and_rerun_selects_one():
    assert ev.observer_names(compose([])["viz"]) == []
    viz = compose(["viz=rerun", "viz.save=x.rrd"])["viz"]
    assert ev.observer_names(viz) == ["rerun"] and viz["save"] == "x.rrd"
    assert ev.observer_names({"observers": "rerun, other"}) == ["rerun", "other"]
    assert "rerun" in ev.available()


@pytest.mark.slow  # closed loop
def test_a_run_sends_demonstration_captures_estimates_commands_and_result(tmp_path):
    s = loop.run(_cfg(["task=gear", "seed=0"], ["events_testing:Recorder"]), tmp_path / "run", echo=lambda _: None)
    records = [json.loads(line) for line in (tmp_path / "run" / "iterations.jsonl").read_text().splitlines()]
    n = s["iterations"]
    assert s["status"] == "converged" and n == len(records) >= 2
    kinds = _kinds()
    assert kinds[0] == "demonstration" and kinds[-1] == "result" and Recorder.closed == 1
    assert kinds.count("capture") == kinds.count("estimated") == n
    # one command per shift, with the motion the run log says was sent
    cmds = [e for e in Recorder.events if e.kind == "command"]
    shifts = [r for r in records if r["action"] == "shift"]
    assert len(cmds) == len(shifts) == n - 1
    for c, r in zip(cmds, shifts):
        assert c.iteration == r["iteration"] and c.step == "full"
        assert c.command.x_mm == pytest.approx(r["command_sent"]["x_mm"], abs=1e-3)
    est = [e for e in Recorder.events if e.kind == "estimated"]
    assert [e.iteration for e in est] == list(range(n))
    for e, r in zip(est, records):  # the estimate and ground truth the record was written from
        assert e.estimate.displacement.x_mm == pytest.approx(r["displacement"]["x_mm"])
        assert e.truth is not None and e.truth.x_mm == pytest.approx(r["true_offset"]["x_mm"], abs=1e-3)
        assert e.goal.shape == e.image.shape and e.tau_mm == 0.25
    caps = [e for e in Recorder.events if e.kind == "capture"]
    assert all(c.image is e.image for c, e in zip(caps, est))  # the estimate is of the image captured
    res = Recorder.events[-1].summary
    assert isinstance(res, RunSummary) and res.status is Status.CONVERGED and res.iterations == n
    assert all(isinstance(e.record, IterationRecord) for e in Recorder.events if e.kind in ("iteration", "command"))
    assert [e.record.to_json() for e in Recorder.events if e.kind == "iteration"] == records  # as the run log wrote them


@pytest.mark.slow  # closed loop
def test_a_refused_step_is_sent_with_its_reason(tmp_path):
    with pytest.raises(SafetyError):
        loop.run(_cfg(["task=gear", "seed=0", "safety.max_step_mm=0.5"], ["events_testing:Recorder"]), tmp_path / "r",
                 echo=lambda _: None)
    ref = [e for e in Recorder.events if e.kind == "refusal"]
    assert len(ref) == 1 and "max_step_mm" in ref[0].reason and ref[0].record.action is Action.REFUSED
    assert "command" not in _kinds()
    res = Recorder.events[-1]
    assert res.kind == "result" and res.summary.status is Status.REFUSED and "max_step_mm" in res.summary.error


@pytest.mark.slow  # closed loop
def test_a_failing_observer_warns_once_and_the_run_goes_on(tmp_path, capsys):
    s = loop.run(_cfg(["task=block", "seed=1"], ["events_testing:Broken", "events_testing:Recorder"]), tmp_path / "r",
                 echo=lambda _: None)
    err = capsys.readouterr().err
    assert s["status"] == "converged" and (tmp_path / "r" / "summary.json").is_file()
    assert err.count("observer 'events_testing:Broken' failed") == 1 and "viewer went away" in err
    assert Broken.calls == len(Recorder.events) > 4  # still called for every event, silently
    assert _kinds()[-1] == "result" and Recorder.closed == 1


def test_observer_options_come_from_the_viz_node():
    obs = ev.build_observer("events_testing:Recorder", {"observers": ["x"], "label": "top", "save": "ignored.rrd"})
    assert obs.label == "top"  # keys the constructor does not take are left out
    obs = ev.build_observer("events_testing:Recorder", {"label": "top", "events_testing:Recorder": {"label": "own"}})
    assert obs.label == "own"
    with pytest.raises(ConfigError) as e:
        ev.build_observer("events_testing:Recorder", {"events_testing:Recorder": {"colour": 1}})
    assert_says(e, key="events_testing:Recorder", says=["has no option 'colour'", "its options are: ", "label"])


def test_unknown_observer_names_the_registered_ones(tmp_path):
    with pytest.raises(ConfigError) as e:
        loop.run(_cfg(["task=gear"], ["nope"]), tmp_path / "r", echo=lambda _: None)
    assert_says(e, value="nope", says=["unknown observer", "rerun"])


def test_the_inlier_mask_is_the_fits_inliers_else_the_pairs_it_was_given():
    from tkc.types import Estimate, Matches, Pose2D

    m = Matches(np.zeros((3, 2)), np.zeros((3, 2)), np.ones(3))
    est = Estimate.of(Pose2D(), "full", matches=m, residual_mm=0.0, used=np.array([True, True, False]))
    assert ev.inlier_mask(est).tolist() == [True, True, False]
    est.inliers = np.array([True, False, False])
    assert ev.inlier_mask(est).tolist() == [True, False, False]
    assert ev.inlier_mask(Estimate.of(Pose2D(), "refused", matches=m, residual_mm=math.inf)) is None
    assert not hasattr(ev, "step_kind") and not hasattr(ev, "estimate_field")  # kind is Estimate.kind


def _checked(overrides):
    """``settings.validate`` of the composed overrides, naming sources as ``tkc run`` does."""
    from tkc import provenance, settings

    c = compose(overrides)
    return settings.validate(c, lambda k: provenance.find(k, overrides, {"task": c["task"]["name"]}, "config", []))


def test_observer_options_are_checked_in_the_configs_one_pass():
    s = _checked(["task=gear", "viz=rerun", "viz.save=run.rrd"])
    assert s.observers["rerun"]["save"] == "run.rrd" and s.observers["rerun"]["heatmaps"] is True
    with pytest.raises(ConfigError) as e:  # a wrong type of the observer's own option, before anything is built
        _checked(["task=gear", "viz=rerun", "+viz.rerun.heatmaps=maybe"])
    assert_says(e, key="viz.rerun.heatmaps", value="'maybe'", allowed="true or false",
                source="the override +viz.rerun.heatmaps=maybe")
    with pytest.raises(ConfigError) as e:  # a shared key is named as it was set
        _checked(["task=gear", "viz=rerun", "viz.save=3"])
    assert str(e.value).startswith("viz.save must be ") and str(e.value).endswith("(from the override viz.save=3)")


def test_a_run_builds_its_observers_from_the_checked_options():
    cfg = _cfg(["task=gear"], ["events_testing:Recorder"])
    cfg["viz"]["events_testing:Recorder"] = {"label": "checked"}
    from tkc import settings

    s = settings.validate(cfg)
    assert s.observers == {"events_testing:Recorder": {"label": "checked"}}
    obs = ev.build_observers(s)
    assert [o.label for o in obs.observers] == ["checked"]


def test_a_failing_sink_stops_the_run_and_a_failing_observer_does_not():
    class Full:
        def handle(self, event):
            raise OSError("no space left on device")

    class Seen:
        def __init__(self):
            self.events = []

        def handle(self, event):
            self.events.append(event)

    warned: list[str] = []
    seen = Seen()
    stream = ev.Stream([seen], ev.Observers([Full(), seen], warn=warned.append))
    stream.emit(ev.Capture(0, None))
    assert len(seen.events) == 2 and len(warned) == 1  # sink first, then the observers; one warning
    with pytest.raises(OSError, match="no space"):
        ev.Stream([Full()], ev.Observers([seen])).emit(ev.Capture(1, None))
    assert len(seen.events) == 2  # the observers get nothing the run log could not write


def test_the_payloads_are_typed_records_and_json_from_older_callers_is_read_as_the_files_are():
    from events_testing import fake_estimate

    est = fake_estimate()
    it = ev.Iteration(0, est, {"iteration": 0, "action": "shift", "command_sent": {"x_mm": 1.0}}, "shift")
    assert isinstance(it.record, IterationRecord) and it.record.action is Action.SHIFT and it.outcome is Outcome.SHIFT
    assert it.record.command_sent == {"x_mm": 1.0}
    assert isinstance(ev.Command(0, est.command).record, IterationRecord)
    assert ev.Refusal(0, "why", {"iteration": 0, "action": "refused"}).record.action is Action.REFUSED
    assert isinstance(ev.Result({"status": "converged", "iterations": 2}).summary, RunSummary)
    assert ev.Result({"kind": "eval", "status": "ok", "n": 3}).summary == EvalSummary(status=Status.OK, n=3)
    with pytest.raises(ValueError, match="action"):  # a damaged record is refused as iterations.jsonl's would be
        ev.Iteration(0, est, {"action": "x"}, "shift")


def test_observers_get_the_summary_as_it_was_at_the_end_with_the_error():
    got = []

    class Keep(ev.Observer):
        def on_result(self, e):
            got.append(e.summary)

    summary = RunSummary(status=Status.MAX_ITERS, iterations=1)
    obs = ev.Observers([Keep()], summary=summary)
    obs.close(SafetyError("a step of 9 mm exceeds safety.max_step_mm=8"))
    assert got[0] is not summary and summary.status is Status.MAX_ITERS  # a copy: the loop's is untouched
    assert (got[0].status, got[0].error_type, got[0].iterations) == (Status.REFUSED, "SafetyError", 1)
