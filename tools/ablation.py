#!/usr/bin/env python
"""The ablation the framework exists for: descriptor (the registration field) x estimation stage,
on the object suite under ``+experiment=stress``, one table.

    python tools/ablation.py --out ablation --seeds 10
    python tools/ablation.py --descriptors contact sift ncc --stages default no_refine --tasks gear key
    python tools/ablation.py --descriptors contact dino_vits8 -- descriptor.weights=PATH   # with real weights

Descriptors: any registered one (``tkc plugins``); the template's ``template_grad`` once the plugin
template is installed. Stages: ``default`` (global search + refinement + verification on the
descriptor's field), ``no_refine`` (the search grid's precision only), ``keypoints`` (the keypoint
fit alone, ``pipeline.contact=false``: the descriptor's correspondences and the solver decide), or
any stage plugin as ``KIND=NAME`` (``--stages default refiner=mine search=mine``: the registration
stages are plugin kinds, docs/estimation.md).
Per row: success %, false convergences in position and in rotation (converged, true error beyond
``loop.success_mm`` / ``success_deg``), ambiguous / refused / theta-free ends, the median final
error of the successes, and the median ms per estimate (describe + match + solve + register +
refine + verify, from each run's iterations.jsonl). Every run folder stays under OUT.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from object_suite import AMBIGUOUS, TASKS, markdown_table, outcome, run_one  # noqa: E402

STAGES = {"default": [], "no_refine": ["pipeline.refine=false"], "keypoints": ["pipeline.contact=false"]}


def estimate_ms(run_dir: Path) -> list[float]:
    """Milliseconds per estimate of one run (its iterations.jsonl timings)."""
    out = []
    path = run_dir / "iterations.jsonl"
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                t = json.loads(line).get("timings_s") or {}
            except json.JSONDecodeError:
                continue
            if t:
                out.append(1000.0 * sum(float(v) for v in t.values()))
    return out


def _cell(c: Counter, runs: int) -> str:
    """``successes/runs`` with ``(+N theta free)`` and ``, N FALSE`` where they occur."""
    out = f"{c['success']}/{runs}"
    if c["theta_free"]:
        out += f" (+{c['theta_free']} theta free)"
    if c["false_convergence"]:
        out += f", {c['false_convergence']} FALSE"
    return out


def false_kind(s: dict, success_deg: float) -> str:
    """``position`` or ``rotation``: what a false convergence got wrong."""
    return "position" if (s.get("final_error_mm") or 0.0) >= 0.5 else "rotation"


def _stage(text: str) -> str:
    """A stage preset or ``KIND=NAME`` of a registration-stage plugin."""
    kind = text.split("=", 1)[0]
    if text in STAGES or "=" in text and kind in ("search", "refiner", "verifier"):
        return text
    raise argparse.ArgumentTypeError(f"unknown stage {text!r}: one of {', '.join(sorted(STAGES))} or search=NAME, "
                                     f"refiner=NAME, verifier=NAME")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="ablation")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--protocol", default="stress")
    ap.add_argument("--tasks", nargs="+", default=TASKS)
    ap.add_argument("--descriptors", nargs="+", default=["contact", "sift", "ncc"])
    ap.add_argument("--stages", nargs="+", default=["default"], type=_stage,
                    help=f"{', '.join(sorted(STAGES))} or KIND=NAME of a search, refiner or verifier plugin")
    ap.add_argument("extra", nargs="*", help="config overrides for every run (after --)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    rows, per_task = [], {}
    for desc in a.descriptors:
        for stage in a.stages:
            t0, c, falses, errs, ms = time.perf_counter(), Counter(), Counter(), [], []
            n = 0
            for task in a.tasks:
                for seed in range(a.seeds):
                    extra = [f"descriptor={desc}", *STAGES.get(stage, [stage]), *a.extra]
                    sub = out / f"{desc}-{stage.replace('=', '-')}"
                    s = run_one(task, seed, a.protocol or None, extra, sub)
                    o = outcome(s)
                    c[o] += 1
                    cell = per_task.setdefault(f"{desc} / {stage}", {}).setdefault(task, Counter())
                    cell[o] += 1
                    n += 1
                    if o == "false_convergence":
                        falses[false_kind(s, 2.0)] += 1
                    if o == "success" and s.get("final_error_mm") is not None:
                        errs.append(float(s["final_error_mm"]))
                    ms += estimate_ms(sub / task / f"{seed:03d}")
            determinable = [t for t in a.tasks if t not in AMBIGUOUS]
            rows.append({"descriptor": desc, "stage": stage, "tasks": len(a.tasks), "runs": n,
                         "success_%": round(100 * c["success"] / max(n, 1), 1),
                         "false_conv_position": falses["position"], "false_conv_rotation": falses["rotation"],
                         "theta_free": c["theta_free"], "ambiguous": c["ambiguous"], "refused": c["refused"],
                         "other": n - sum(c[k] for k in ("success", "false_convergence", "theta_free", "ambiguous", "refused")),
                         "median_final_error_mm": round(statistics.median(errs), 3) if errs else None,
                         "median_ms_per_estimate": round(statistics.median(ms), 1) if ms else None,
                         "determinable_tasks": len(determinable), "wall_s": round(time.perf_counter() - t0, 1)})
            print(json.dumps(rows[-1]), flush=True)
    table = markdown_table(rows)
    # per task: successes (theta-free ends in brackets) / runs, and false convergences marked
    tasks = [{"configuration": k, **{t: _cell(v.get(t, Counter()), a.seeds) for t in a.tasks}} for k, v in per_task.items()]
    table += "\n\n" + markdown_table(tasks)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    from tkc.errors import TkcError

    try:
        sys.exit(main())
    except TkcError as e:
        print(f"ablation: {e}", file=sys.stderr)
        sys.exit(2)
