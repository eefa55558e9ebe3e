#!/usr/bin/env python
"""Whether two sets of closed-loop runs estimated the same: every iteration's dP, kind and action.

    python tools/object_suite.py --out before --seeds 4 --tasks gear key block washer hexhead bars
    (change the code)
    python tools/object_suite.py --out after --seeds 4 --tasks gear key block washer hexhead bars
    python tools/compare_runs.py before after [--tol-mm 1e-4 --tol-deg 1e-3]

Runs are matched by their folder below each root (``TASK/SEED`` for the object suite). Prints one
line per run (iterations, the largest dP difference in mm and degrees, whether every kind and
action agrees) and a verdict; exit 0 when every run agrees within the tolerances (default: the
4 decimals the loop prints), 1 otherwise, 2 when a root holds no runs.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def records(path: Path) -> list[dict]:
    """The records of one run's ``iterations.jsonl`` (an empty list when it has none)."""
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def differences(a: list[dict], b: list[dict]) -> tuple[float, float, bool]:
    """``(largest |dx| or |dz| in mm, largest |dtheta| in deg, kinds and actions all equal)`` over
    the iterations both runs have; a different number of iterations is a disagreement."""
    mm = deg = 0.0
    same = len(a) == len(b)
    for ra, rb in zip(a, b):
        da, db = ra.get("displacement") or {}, rb.get("displacement") or {}
        for k in ("x_mm", "z_mm"):
            mm = max(mm, abs(float(da.get(k, math.nan)) - float(db.get(k, math.nan))))
        deg = max(deg, abs(float(da.get("theta_deg", math.nan)) - float(db.get("theta_deg", math.nan))))
        same &= ra.get("kind") == rb.get("kind") and ra.get("action") == rb.get("action")
    return mm, deg, same


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--tol-mm", type=float, default=1e-4, help="largest dP difference in x or z that agrees (mm)")
    ap.add_argument("--tol-deg", type=float, default=1e-3, help="largest theta difference that agrees (deg)")
    a = ap.parse_args(argv)
    runs = sorted(p.parent.relative_to(a.before) for p in a.before.rglob("iterations.jsonl"))
    if not runs:
        print(f"compare_runs: no iterations.jsonl below {a.before}; give two folders of runs "
              f"(e.g. tools/object_suite.py --out)", file=sys.stderr)
        return 2
    bad = 0
    print(f"{'run':<16} {'iters':>9} {'max |d xz| mm':>14} {'max |d th| deg':>15} {'kinds/actions':>14}")
    for rel in runs:
        ra, rb = records(a.before / rel / "iterations.jsonl"), records(a.after / rel / "iterations.jsonl")
        mm, deg, same = differences(ra, rb)
        ok = same and mm <= a.tol_mm and deg <= a.tol_deg  # NaN (a missing value) is never <= tol
        if rb:
            bad += not ok
        if not rb:
            ok = False
            bad += 1
            print(f"{str(rel):<16} {len(ra):>4}/{len(rb):<4} {'missing in ' + str(a.after):>45}   <-")
            continue
        print(f"{str(rel):<16} {len(ra):>4}/{len(rb):<4} {mm:>14.2e} {deg:>15.2e} {'same' if same else 'DIFFER':>14}"
              f"{'' if ok else '   <-'}")
    print(f"{len(runs) - bad} of {len(runs)} runs agree (dP within {a.tol_mm} mm, {a.tol_deg} deg; same kinds and actions)")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
