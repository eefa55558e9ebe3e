"""tkc_classic.refine: the default refiner (refiner=direct) conforms to its contract, and the kit
catches a refiner that returns the inverse or a warp in its own scale's pixels (moved from test_stages.py)."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_classic.refine import DirectRefiner

from tkc import testing


def _inverse(w: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.vstack([w, [0.0, 0.0, 1.0]]))[:2]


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


def test_the_default_refiner_conforms_as_tkc_plugins_check_builds_it():
    r = testing.check("refiner", "direct")
    assert r.status == "ok", str(r)


@pytest.mark.parametrize("check, stage, words", [
    (testing.check_refiner, InverseRefiner(), "full-resolution goal -> current"),
    (testing.check_refiner, ScaledFrameRefiner(), "full-resolution goal -> current"),
], ids=["inverse", "scaled frame"])
def test_the_kit_catches_a_stage_in_the_wrong_frame_or_direction(check, stage, words):
    with pytest.raises(testing.ConformanceError, match=words):
        check(stage)
