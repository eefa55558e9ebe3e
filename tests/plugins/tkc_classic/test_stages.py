"""The default registration stages (search=grid, refiner=direct, verifier=rivals) conform to their
contracts, and the conformance kit catches a stage that returns an inverse transform, a warp in
the wrong frame, the wrong pose, or a verdict that verifies anything."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_classic.refine import DirectRefiner
from tkc_classic.search import GridSearch
from tkc_classic.verify import RivalsVerifier

from tkc import alignment as al
from tkc import testing
from tkc.registration import Hypothesis


def _inverse(w: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.vstack([w, [0.0, 0.0, 1.0]]))[:2]


class InverseSearch(GridSearch):
    def propose(self, prepared, current, context):
        return [_inverse(w) for w in super().propose(prepared, current, context)]


class CoarseFrameSearch(GridSearch):
    """Returns its warps in its own coarse grid's pixels."""

    def propose(self, prepared, current, context):
        out = [w.copy() for w in super().propose(prepared, current, context)]
        for w in out:
            w[:, 2] /= context.coarse_scale
        return out


class InverseRefiner(DirectRefiner):
    def refine(self, *a, **k):
        w = super().refine(*a, **k)
        return None if w is None else _inverse(w)


class ScaledFrameRefiner(DirectRefiner):
    """Returns the warp in the pixels of the scale it aligned at."""

    def refine(self, goal, current, warp, scale, **k):
        w = super().refine(goal, current, warp, scale, **k)
        if w is not None:
            w = w.copy()
            w[:, 2] /= scale
        return w


class InverseVerifier(RivalsVerifier):
    def judge(self, prepared, case, context, refiner):
        r = super().judge(prepared, case, context, refiner)
        if r.best is not None:
            w = _inverse(r.best.warp)
            r.best = Hypothesis(w, al.warp_to_pose(w, context.calibration), r.best.ncc, r.best.coverage, r.best.residual)
        return r


class CredulousVerifier(RivalsVerifier):
    def judge(self, prepared, case, context, refiner):
        r = super().judge(prepared, case, context, refiner)
        r.verified, r.ambiguous = True, False
        return r


@pytest.mark.parametrize("kind, name", [("search", "grid"), ("refiner", "direct"), ("verifier", "rivals")])
def test_the_default_stages_conform_as_tkc_plugins_check_builds_them(kind, name):
    r = testing.check(kind, name)
    assert r.status == "ok", str(r)


@pytest.mark.parametrize("check, stage, words", [
    (testing.check_search, InverseSearch(), "it is the inverse"),
    (testing.check_search, CoarseFrameSearch(), "full-resolution pixels"),
    (testing.check_refiner, InverseRefiner(), "full-resolution goal -> current"),
    (testing.check_refiner, ScaledFrameRefiner(), "full-resolution goal -> current"),
    (testing.check_verifier, InverseVerifier(), "is not the known motion"),
    (testing.check_verifier, CredulousVerifier(), "unrelated textured field was verified"),
], ids=lambda x: type(x).__name__ if not callable(x) or isinstance(x, object) and not hasattr(x, "__name__") else x.__name__)
def test_the_kit_catches_a_stage_in_the_wrong_frame_or_direction(check, stage, words):
    with pytest.raises(testing.ConformanceError, match=words):
        check(stage)


def test_moved_fields_are_the_goal_moved_by_the_known_warp():
    goal, cur, w = testing.moved_fields()
    s = al.score(goal, cur, w, 1)
    assert s.ncc > 0.99 and s.coverage > 0.8
    assert al.score(goal, cur, _inverse(w), 1).ncc < 0.3
