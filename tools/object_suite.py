#!/usr/bin/env python
"""The object suite: the closed loop (Algorithm 1) on every object, one table per object and one
summary table, with the same default configuration for all of them.

    python tools/object_suite.py --out suite --seeds 40                 # +experiment=stress
    python tools/object_suite.py --out suite --protocol paper_protocol  # the paper's protocol
    python tools/object_suite.py --out suite --tasks key thread -- pipeline.contact=false   # an ablation
    python tools/object_suite.py --out suite --offline 200              # the offline 200-trial protocol

Objects (conf/task): gear, block, key, text (tuned on in round 1) and coin, pads, relief, thread,
grid, studs (thread, grid and studs are genuinely ambiguous: straight ridges, a regular pad
array, a lattice of round studs with an 8 mm period), washer (rotationally symmetric: x, z are
fixed, theta is not), bars (straight bars of random widths 6 degrees off the z axis: free along
them) and hexhead (a flat hexagonal head with raised lettering, the contact growing with the press).
Outcomes: success (converged, true error < loop.success_mm and < 2 deg), false convergence (converged but off),
ambiguous / refused (ended with a reason), bound (a step refused at a safety bound), max_iters.
Runs in-process (no subprocess per run); every run folder is kept under OUT/<task>/<seed>.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

from tkc.eval.table import markdown  # the one markdown table writer

TASKS = ["gear", "block", "key", "text", "coin", "pads", "relief", "thread", "grid", "studs", "washer", "bars", "hexhead"]
AMBIGUOUS = {"thread", "grid", "studs", "bars"}  # the contact does not determine the pose
SYMMETRIC = {"washer"}  # the contact does not determine the rotation: x, z with theta free is a success


def markdown_table(rows: list[dict]) -> str:
    """One markdown table of ``rows`` (the first row's keys are the columns)."""
    return markdown(rows, columns=list(rows[0]), fmt=str).rstrip("\n")


def outcome(s: dict) -> str:
    if s.get("converged"):  # success: the true position and rotation (2 x loop.tau_deg) errors hold
        if not s.get("success"):
            return "false_convergence"
        return "theta_free" if s.get("theta_free") else "success"  # theta free: x, z only, no rotation claimed
    st = s.get("status", "error")
    if st in ("refused", "error") and "beyond safety." in str(s.get("reason", s.get("error", ""))):
        return "bound"  # a step refused at a safety bound (the loop raises SafetyError: status error)
    return st if st in ("ambiguous", "refused", "max_iters", "interrupted") else "error"


def run_one(task: str, seed: int, protocol: str | None, extra: list[str], out: Path) -> dict:
    from tkc import loop
    from tkc.errors import TkcError
    from tkc.app import compose

    overrides = [f"task={task}", f"seed={seed}", *([f"+experiment={protocol}"] if protocol else []), *extra]
    cfg = compose("config", overrides)
    d = out / task / f"{seed:03d}"
    if d.exists():
        import shutil

        shutil.rmtree(d)
    try:
        s = loop.run(cfg, d, echo=lambda *_: None)
    except TkcError as e:
        s = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {"status": "error", "error": str(e)}
    return s


def offline(task: str, trials: int, extra: list[str], out: Path) -> dict:
    """The paper's offline protocol on one object: ``trials`` grasps at offsets uniform in +-5 mm
    (theta 0), estimated once each with the default pipeline; errors over all trials, over the
    trials whose estimate is ``full`` (verified, unambiguous: the ones the loop would trust) and
    over those whose keypoints truly lie in the current view."""
    import csv

    import numpy as np

    from tkc.app import compose
    from tkc.eval.dataset import read_dataset
    from tkc.eval.evaluate import evaluate
    from tkc.eval.generate import generate

    ds_dir = out / "datasets" / task
    if not (ds_dir / "dataset.json").exists():
        generate(compose("config", [f"task={task}", "seed=1000"]), ds_dir, trials, 5.0, 0.0, progress="false",
                 echo=lambda *_: None)
    job = out / "offline" / task
    evaluate(compose("eval", [f"task={task}", f"dataset={ds_dir}", "eval.cache_dir=null", "eval.figures=0",
                              "eval.progress=false", *extra]), read_dataset(ds_dir), job, echo=lambda *_: None)
    rows = list(csv.DictReader((job / "predictions.csv").open()))
    err = np.array([float(r["error_mm"]) for r in rows])
    full = np.array([r.get("kind") == "full" for r in rows])
    f = err[full]
    vis = np.array([str(r.get("visible")).lower() == "true" for r in rows])
    v = err[vis]
    return {"task": task, "trials": len(rows), "median_mm": round(float(np.median(err)), 4), "mean_mm": round(float(err.mean()), 4),
            "gross_%": round(100 * float((err > 2.0).mean()), 1), "full_%": round(100 * float(full.mean()), 1),
            "full_median_mm": round(float(np.median(f)), 4) if len(f) else None,
            "full_mean_mm": round(float(f.mean()), 4) if len(f) else None,
            "full_gross": int((f > 2.0).sum()), "full_max_mm": round(float(f.max()), 3) if len(f) else None,
            # the keypoints truly in the current view (the paper's condition for its offline numbers)
            "visible_%": round(100 * float(vis.mean()), 1),
            "visible_median_mm": round(float(np.median(v)), 4) if len(v) else None,
            "visible_mean_mm": round(float(v.mean()), 4) if len(v) else None,
            "visible_gross": int((v > 2.0).sum())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="suite")
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--protocol", default="stress", help="experiment preset (conf/experiment), '' for the defaults")
    ap.add_argument("--tasks", nargs="+", default=TASKS)
    ap.add_argument("--offline", type=int, default=0, metavar="N",
                    help="run the offline protocol with N trials per object instead of the closed loop")
    ap.add_argument("extra", nargs="*", help="config overrides for every run (after --)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.offline:
        rows = []
        for task in a.tasks:
            rows.append(offline(task, a.offline, a.extra, out))
            print(json.dumps(rows[-1]), flush=True)
        table = markdown_table(rows)
        (out / "offline.md").write_text(table + "\n")
        print(table)
        return 0
    rows = []
    for task in a.tasks:
        t0 = time.perf_counter()
        per = []
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            s = run_one(task, seed, a.protocol or None, a.extra, out)
            per.append({"seed": seed, "outcome": outcome(s), "iterations": s.get("iterations"),
                        "final_error_mm": s.get("final_error_mm"), "reason": s.get("reason", s.get("error", ""))})
        c = Counter(p["outcome"] for p in per)
        errs = sorted(p["final_error_mm"] for p in per if p["outcome"] in ("success", "theta_free") and p["final_error_mm"] is not None)
        n = len(per)
        ok = c["success"] + (c["theta_free"] if task in SYMMETRIC else 0)
        row = {"task": task, "ambiguous_object": task in AMBIGUOUS, "runs": n, "success_%": round(100 * ok / n, 1),
               "theta_free": c["theta_free"], "false_convergence": c["false_convergence"], "ambiguous": c["ambiguous"], "refused": c["refused"],
               "bound": c["bound"], "max_iters": c["max_iters"], "error": c["error"],
               "median_final_error_mm": round(errs[len(errs) // 2], 3) if errs else None,
               "mean_iterations": round(sum(p["iterations"] or 0 for p in per) / n, 2), "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        lines = [f"# {task} ({a.protocol or 'defaults'}, seeds {a.first_seed}..{a.first_seed + n - 1})", "",
                 "| seed | outcome | iterations | final error mm | reason |", "|---|---|---|---|---|"]
        lines += [f"| {p['seed']} | {p['outcome']} | {p['iterations']} | {p['final_error_mm']} | {str(p['reason'])[:160]} |" for p in per]
        (out / f"{task}.md").write_text("\n".join(lines) + "\n")
        print(json.dumps(row), flush=True)
    table = markdown_table(rows)
    (out / "table.md").write_text(table + "\n")
    (out / "table.json").write_text(json.dumps(rows, indent=1))
    print(table)
    return 0


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` with a wrong override or object ending in one sentence (exit 2)."""
    from tkc.errors import TkcError

    try:
        return main(argv)
    except TkcError as e:
        print(f"object_suite: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(cli())
