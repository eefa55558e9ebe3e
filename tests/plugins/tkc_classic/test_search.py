"""tkc_classic.search: the default global search (search=grid) conforms to its contract, and the
conformance kit catches a search that returns the inverse transform or warps in its coarse grid's pixels
(moved from test_stages.py)."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_classic.search import GridSearch

from tkc import testing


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


def test_the_default_search_conforms_as_tkc_plugins_check_builds_it():
    r = testing.check("search", "grid")
    assert r.status == "ok", str(r)


@pytest.mark.parametrize("check, stage, words", [
    (testing.check_search, InverseSearch(), "it is the inverse"),
    (testing.check_search, CoarseFrameSearch(), "full-resolution pixels"),
], ids=["inverse", "coarse frame"])
def test_the_kit_catches_a_stage_in_the_wrong_frame_or_direction(check, stage, words):
    with pytest.raises(testing.ConformanceError, match=words):
        check(stage)
