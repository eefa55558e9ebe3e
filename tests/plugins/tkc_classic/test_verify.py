"""tkc_classic.verify: the default verifier (verifier=rivals) conforms to its contract, and the kit
catches a verifier that reports the inverse pose or verifies anything (moved from test_stages.py)."""
from __future__ import annotations

import numpy as np
import pytest
from tkc_classic.verify import RivalsVerifier

from tkc import alignment as al
from tkc import testing
from tkc.registration import Hypothesis


def _inverse(w: np.ndarray) -> np.ndarray:
    return np.linalg.inv(np.vstack([w, [0.0, 0.0, 1.0]]))[:2]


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


def test_the_default_verifier_conforms_as_tkc_plugins_check_builds_it():
    r = testing.check("verifier", "rivals")
    assert r.status == "ok", str(r)


@pytest.mark.parametrize("check, stage, words", [
    (testing.check_verifier, InverseVerifier(), "is not the known motion"),
    (testing.check_verifier, CredulousVerifier(), "unrelated textured field was verified"),
], ids=["inverse", "credulous"])
def test_the_kit_catches_a_stage_in_the_wrong_frame_or_direction(check, stage, words):
    with pytest.raises(testing.ConformanceError, match=words):
        check(stage)
