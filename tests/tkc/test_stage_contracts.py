"""What the registration stages return is checked where it arrives (:mod:`tkc.contracts`): a stage
that returns garbage at run time -- a wrong type or shape, a non-finite warp or pose, a hypothesis
outside the prior -- ends that estimate as ``refused`` (values) or the run as a PluginError (types),
in one sentence naming the stage plugin and suggesting ``tkc plugins --check``; nothing moves."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from tkc_classic.refine import DirectRefiner
from tkc_classic.search import GridSearch
from tkc_classic.verify import RivalsVerifier

from tkc import alignment as al
from tkc import contracts, testing
from tkc.contact import ContactEstimator
from tkc.errors import PluginError
from tkc.geometry import SensorCalibration
from tkc.registration import Hypothesis
from tkc.types import Pose2D

NAN_WARP = np.full((2, 3), np.nan)
WILD = al.rotation_warp(30.0, (159.5, 119.5))  # 30 deg: outside the 10 deg prior


class Search(GridSearch):
    name = "broken"

    def __init__(self, change):
        super().__init__()
        self.change = change

    def propose(self, prepared, current, context):
        return self.change(super().propose(prepared, current, context))


class Refiner(DirectRefiner):
    name = "broken"

    def __init__(self, change):
        self.change = change

    def refine(self, *a, **k):
        w = super().refine(*a, **k)
        return w if w is None else self.change(w)


class Verifier(RivalsVerifier):
    name = "broken"

    def __init__(self, change):
        self.change = change

    def judge(self, prepared, case, context, refiner):
        return self.change(super().judge(prepared, case, context, refiner), context)


def _best_pose(pose):
    def change(res, context):
        res.best = Hypothesis(res.best.warp, pose, res.best.ncc, res.best.coverage, res.best.residual)
        return res
    return change


def _cautious_nan(res, context):
    res.cautious_pose = Pose2D(math.nan, 0.0, 0.0)
    return res


BROKEN = {  # id: (stage, what it returns, refused (True) or a PluginError (False), what the sentence says)
    "search-dict": ("search", lambda ws: {0: ws[0]}, False, r"returned dict from propose\(\), not a list of 2x3 warps"),
    "search-3x3": ("search", lambda ws: [np.vstack([w, [0, 0, 1]]) for w in ws], False,
                   r"returned a warp of shape \[3, 3\] from propose\(\), not 2x3"),
    "search-list": ("search", lambda ws: [w.tolist() for w in ws], False, r"returned list from propose\(\), not a 2x3 numpy warp"),
    "search-complex": ("search", lambda ws: [w.astype(complex) for w in ws], False,
                       r"returned a warp of dtype complex128 from propose\(\), not a real number type"),
    "search-too-many": ("search", lambda ws: ws * 9, False, r"returned \d+ warps from propose\(\); at most context.candidates = 8"),
    "search-nan": ("search", lambda ws: [NAN_WARP, *ws], True, r"returned a non-finite warp from propose\(\) \(nan, nan"),
    "search-outside-prior": ("search", lambda ws: [WILD, *ws[1:]], True,
                             r"proposed a hypothesis outside the prior \(\+30.00 deg, .*the prior is 10 deg and 9 mm\)"),
    "refiner-tuple": ("refiner", lambda w: (True, w), False, r"returned tuple from refine\(\), not a 2x3 numpy warp"),
    "refiner-3x3": ("refiner", lambda w: np.vstack([w, [0, 0, 1]]), False, r"returned a warp of shape \[3, 3\] from refine\(\)"),
    "refiner-nan": ("refiner", lambda w: w * np.nan, True, r"returned a non-finite warp from refine\(\)"),
    "verifier-dict": ("verifier", lambda res, ctx: vars(res), False, r"returned dict from judge\(\), not a tkc.registration.ContactResult"),
    "verifier-nan-pose": ("verifier", _best_pose(Pose2D(math.nan, 0.0, 0.0)), True, r"returned a non-finite best.pose from judge\(\)"),
    "verifier-nan-step": ("verifier", _cautious_nan, True, r"returned a non-finite cautious_pose from judge\(\)"),
    "verifier-outside-prior": ("verifier", _best_pose(Pose2D(0.5, 0.2, 30.0)), True,
                               r"vouched for a pose outside the prior from judge\(\) \(\+30.00 deg; the prior is 10 deg\)"),
}
STAGES = {"search": Search, "refiner": Refiner, "verifier": Verifier}


@pytest.fixture(scope="module")
def estimator():
    """A textured field moved by a known motion, its goal prepared once (no chance level, no repeats: fast)."""
    goal, cur, truth = testing.moved_fields()
    ce = ContactEstimator(SensorCalibration(), field=lambda im, bg: im, chance_margin=1.0, repeats=False)
    ce.set_goal(goal, None)
    return ce, cur


def test_the_default_stages_pass_the_run_time_checks(estimator):
    ce, cur = estimator
    res = ce.estimate(cur)
    assert res.verified and not res.ambiguous and abs(res.best.pose.theta_deg + 4.0) < 0.1


@pytest.mark.parametrize("case", list(BROKEN), ids=list(BROKEN))
def test_a_stage_returning_garbage_is_named_in_one_sentence(estimator, case):
    ce, cur = estimator
    kind, change, refused, says = BROKEN[case]
    default = getattr(ce, kind)
    setattr(ce, kind, STAGES[kind](change))
    try:
        facts = {"key": kind, "value": "'broken'", "says": [f"test_stage_contracts:{STAGES[kind].__name__}",
                                                            "run 'tkc plugins --check'"]}
        if refused:  # a value: this estimate is refused, nothing to move
            res = ce.estimate(cur)
            assert res.best is None and not res.verified
            text = testing.assert_says(res.reason, **facts, allowed="the estimate is refused; run 'tkc plugins "
                                                                    "--check' to see what its contract asks")
        else:  # a type or shape: the plugin is broken for every estimate
            with pytest.raises(PluginError) as e:
                ce.estimate(cur)
            assert not isinstance(e.value, contracts.StageRefused)
            text = testing.assert_says(e, **facts)
        assert re.search(says, text), text  # what it returned, from which method
    finally:
        setattr(ce, kind, default)


def test_the_search_s_prior_allows_its_own_grid_rounding():
    """An angle grid that overshoots the prior by half a step (3 deg prior, 2 deg steps -> 4 deg) and a
    shift one coarse cell beyond it are the grid's rounding, not a breach."""
    from tkc.registration import RegistrationContext

    ctx = RegistrationContext(max_rotation_deg=3.0)
    c = ctx.center_px
    ok = [al.rotation_warp(4.0, c, (ctx.max_shift_px + 7.0, -ctx.max_shift_px))]
    assert contracts.search_warps(Search(None), ok, ctx)[0] is ok[0]
    with pytest.raises(contracts.StageRefused, match="outside the prior"):
        contracts.search_warps(Search(None), [al.rotation_warp(4.1, c)], ctx)
    with pytest.raises(contracts.StageRefused, match="outside the prior"):
        contracts.search_warps(Search(None), [al.rotation_warp(0.0, c, (ctx.max_shift_px + 9.0, 0.0))], ctx)


def test_a_refiner_that_fails_returns_none_and_that_is_allowed():
    assert contracts.refined_warp(Refiner(None), None) is None


BROKEN_DIST = '''
import numpy as np
from tkc_classic.search import GridSearch
from tkc_classic.verify import RivalsVerifier
from tkc.registration import Hypothesis
from tkc.types import Pose2D


class Homogeneous(GridSearch):
    """Returns 3x3 warps (with the homogeneous row): a shape its contract does not allow."""

    def propose(self, prepared, current, context):
        return [np.vstack([w, [0.0, 0.0, 1.0]]) for w in super().propose(prepared, current, context)]


class NanPose(RivalsVerifier):
    """Vouches for a NaN pose."""

    def judge(self, prepared, case, context, refiner):
        r = super().judge(prepared, case, context, refiner)
        r.best = Hypothesis(r.best.warp, Pose2D(float("nan"), 0.0, 0.0), r.best.ncc, r.best.coverage)
        return r
'''


@pytest.mark.slow
def test_broken_stages_registered_by_config_end_the_run_in_one_sentence_and_nothing_moves(tmp_path, monkeypatch):
    """In the closed loop: a verifier's NaN pose refuses the estimate (status refused, no command);
    a search's 3x3 warps end the run while the demonstration is prepared (status error)."""
    from tkc_testing import compose, fake_dist

    from tkc import config, loop
    from tkc.errors import TkcError

    site = tmp_path / "site"
    fake_dist(site, "broken-stages", {"tkc.search": {"homogeneous": "broken_stages:Homogeneous"},
                                      "tkc.verifier": {"nan_pose": "broken_stages:NanPose"}},
              {"broken_stages/__init__.py": BROKEN_DIST})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(config, "_registered", False)
    hint = "; run 'tkc plugins --check' to see what its contract asks"

    fast = ["pipeline.chance_margin=1.0", "pipeline.repeats=false", "loop.max_iters=2"]  # no chance level, no repeats
    summary = loop.run(compose(["task=gear", "verifier=nan_pose", *fast]), tmp_path / "v", echo=lambda *_: None)
    assert summary["status"] == "refused", summary
    assert summary["reason"].startswith("verifier 'nan_pose' (broken_stages:NanPose from broken-stages 0.1.0) returned "
                                        "a non-finite best.pose from judge()")
    assert summary["reason"].endswith("; the estimate is refused" + hint)
    (rec,) = [json.loads(line) for line in (tmp_path / "v" / "iterations.jsonl").read_text().splitlines()]
    assert rec["action"] == "refused" and not any((rec.get("command") or {}).values())
    assert summary["final_error_mm"] == summary["initial_error_mm"] > 1.0  # nothing moved

    with pytest.raises(TkcError) as e:
        loop.run(compose(["task=gear", "search=homogeneous"]), tmp_path / "s", echo=lambda *_: None)
    msg = str(e.value)
    assert msg.startswith("search 'homogeneous' (broken_stages:Homogeneous from broken-stages 0.1.0) returned a warp "
                          "of shape [3, 3] from propose(), not 2x3") and msg.endswith(hint) and "\n" not in msg
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert s["status"] == "error" and msg in s["error"] and not (tmp_path / "s" / "iterations.jsonl").exists()
    assert not (tmp_path / "s" / "error.txt").exists()  # a sentence, not a traceback


class TurningRefiner(DirectRefiner):
    """Turns every first (4 px per cell) refinement 15 deg past the prior about the sensor's centre,
    as the washer's free rotation did; the finer refinements are the default's."""

    name = "turning"

    def refine(self, goal, current, warp, scale, *a, **k):
        w = super().refine(goal, current, warp, scale, *a, **k)
        if w is None or scale != 4:
            return w
        turn = np.vstack([al.rotation_warp(15.0, (159.5, 119.5)), [0.0, 0.0, 1.0]])
        return (turn @ np.vstack([w, [0.0, 0.0, 1.0]]))[:2]


def test_when_every_refinement_turns_past_the_prior_the_unrefined_hypotheses_are_kept(estimator):
    ce, cur = estimator
    default = ce.refiner
    ce.refiner = TurningRefiner()
    try:
        res = ce.estimate(cur)
    finally:
        ce.refiner = default
    # before: every candidate was dropped and the estimate refused as "no contact that overlaps"
    assert "no contact that overlaps" not in res.reason
    assert res.verified and res.best is not None and abs(res.best.pose.theta_deg + 4.0) < 0.1, res.reason
