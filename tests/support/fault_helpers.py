"""Helpers of the fault-injection tests (tests/tkc/test_faults.py, tests/tkc/test_fuzz.py)."""
from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import cv2
import numpy as np
import yaml


def tiered(cases, ids, quick):
    """The ``pytest.param``s of a fault matrix: the cases whose id is in ``quick`` (a representative
    few) stay in the quick tier, ``pytest -m "not slow"``; every other case is marked ``slow``.
    CI (``pytest -q``) runs them all. An id in ``quick`` that names no case is an error."""
    import pytest

    ids = list(ids)
    unknown = set(quick) - set(ids)
    assert not unknown, f"tiered: no case has the id(s) {sorted(unknown)}"
    return [pytest.param(*case, id=i, marks=() if i in quick else pytest.mark.slow) for case, i in zip(cases, ids)]


def run_tkc_inprocess(args, capsys=None):
    """``tkc ARGS`` in-process: ``(exit code, stdout, stderr)``."""
    from tkc.cli import main

    if capsys is not None:
        capsys.readouterr()
        rc = main([str(a) for a in args])
        cap = capsys.readouterr()
        return rc, cap.out, cap.err
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return rc, out.getvalue(), err.getvalue()


def one_error_line(err: str) -> str:
    """The single ``tkc: error:`` line of ``err`` (fails if there are more lines or a traceback)."""
    lines = [s for s in err.splitlines() if s.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert lines[0].startswith("tkc: error: "), lines[0]
    msg = lines[0][len("tkc: error: "):]
    assert msg and "\n" not in msg
    return msg


def _no_constant(token: str):
    raise AssertionError(f"{token} in a JSON file: standard JSON has no NaN or Infinity (write null)")


def strict_json(text: str):
    """``json.loads`` that fails on the non-standard tokens NaN, Infinity and -Infinity."""
    return json.loads(text, parse_constant=_no_constant)


def assert_files_parse(root: Path) -> int:
    """Every file below ``root`` parses by its kind (JSON and JSON lines as standard JSON: no NaN or
    Infinity; CSV, YAML, PNG); returns the count."""
    n = 0
    for p in Path(root).rglob("*"):
        if not p.is_file():
            continue
        n += 1
        s = p.suffix.lower()
        if p.name.endswith(".tmp") or ".tmp." in p.name:
            raise AssertionError(f"a temporary file was left behind: {p}")
        if s == ".json":
            strict_json(p.read_text())
        elif s == ".jsonl":
            for line in p.read_text().splitlines():
                strict_json(line)
        elif s == ".csv":
            rows = list(csv.reader(p.open(newline="")))
            assert rows and all(len(r) == len(rows[0]) for r in rows), p
        elif s == ".yaml":
            yaml.safe_load(p.read_text())
        elif s == ".png":
            assert cv2.imread(str(p), cv2.IMREAD_UNCHANGED) is not None, p
        elif s == ".npz":
            with np.load(p) as z:
                list(z.files)
    return n


NONFINITE = '''
"""Third-party stages that return non-finite values (tests of "finite or nothing")."""
import math

import numpy as np
import torch

from tkc.types import Matches, Pose2D, SolverResult

BAD = {"nan": math.nan, "inf": math.inf}


class BadSolver:
    """Returns the pose (bad, 0, 0) with a tight fit (rms 0 mm)."""
    min_points = 2

    def __init__(self, value: str = "nan", **options):
        self.value = value

    def solve(self, goal_mm, current_mm, scores):
        return SolverResult(Pose2D(BAD[self.value], 0.0, 0.0), 0.0, None)


class BadCorrespondence:
    """Every match lands on a non-finite pixel with a perfect score."""

    def __init__(self, value: str = "nan", **options):
        self.value = value

    def match(self, goal, current, goal_uv):
        k = len(goal_uv)
        return Matches(np.asarray(goal_uv, float), np.full((k, 2), BAD[self.value]), np.ones(k))


class BadDescriptor:
    """Descriptors that are all non-finite."""

    def __init__(self, value: str = "nan", **options):
        self.value = value

    def describe(self, images):
        from tkc.types import DenseDescriptors

        out = []
        for im in images:
            h, w = im.shape[:2]
            u, v = torch.arange(0, w, 4, dtype=torch.float32), torch.arange(0, h, 4, dtype=torch.float32)
            out.append(DenseDescriptors(torch.full((8, len(v), len(u)), BAD[self.value]), u, v, (h, w), image=im))
        return out

    def describe_one(self, image):
        return self.describe([image])[0]
'''


def nonfinite_site(site: Path) -> Path:
    """Install the ``tkc-nonfinite`` distribution into ``site`` (real dist-info metadata, no pip):
    ``solver=bad_solver``, ``correspondence=bad_corr``, ``descriptor=bad_desc``, each with an
    option ``value`` (``nan`` or ``inf``)."""
    pkg = site / "tkc_nonfinite"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(NONFINITE)
    info = site / "tkc_nonfinite-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tkc-nonfinite\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(
        "[tkc.solver]\nbad_solver = tkc_nonfinite:BadSolver\n"
        "[tkc.correspondence]\nbad_corr = tkc_nonfinite:BadCorrespondence\n"
        "[tkc.descriptor]\nbad_desc = tkc_nonfinite:BadDescriptor\n")
    return site
