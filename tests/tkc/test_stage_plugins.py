"""A third party replaces one registration stage by config: a real plugin distribution on the path
(``*.dist-info`` with entry points), `tkc run refiner=NAME` uses it and the estimate changes;
`tkc plugins --check` runs its contract's conformance check."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from tkc_testing import fake_dist, run_tkc

FROZEN = '''
from tkc.interfaces import Refiner


class Frozen(Refiner):
    """Returns the start: no refinement (the search grid's precision only)."""

    def refine(self, goal, current, warp, scale, iterations=60, eps=1e-6, blur=1):
        return warp.copy()
'''


def _first_dp(run: Path) -> dict:
    return json.loads((run / "iterations.jsonl").read_text().splitlines()[0])["displacement"]


@pytest.mark.slow
def test_a_third_party_refiner_selected_by_config_changes_the_estimate(tmp_path):
    site = tmp_path / "site"
    fake_dist(site, "frozen-refiner", {"tkc.refiner": {"frozen": "frozen_refiner:Frozen"}},
              {"frozen_refiner/__init__.py": FROZEN})
    env = {"PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    runs = {}
    for name in ("direct", "frozen"):
        r = run_tkc(["run", "task=gear", f"refiner={name}", "loop.max_iters=1", f"hydra.run.dir={tmp_path / name}"],
                    tmp_path, env)
        assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
        runs[name] = _first_dp(tmp_path / name)
    header = r.stdout.splitlines()[0]
    assert " refiner=frozen " in header  # a stage other than the default is named in the run header
    d, f = runs["direct"], runs["frozen"]
    assert max(abs(d[k] - f[k]) for k in ("x_mm", "z_mm")) > 1e-3  # the refiner carries the estimate
    summary = json.loads((tmp_path / "frozen" / "summary.json").read_text())
    assert summary["choices"]["refiner"] == "frozen"
    chk = run_tkc(["plugins", "--check"], tmp_path, env)
    line = next(l for l in chk.stdout.splitlines() if "refiner=frozen" in l)
    assert "failed" in line.lower() and "px from a known motion" in line  # no refinement: the contract's check says so
