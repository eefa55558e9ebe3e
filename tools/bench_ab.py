#!/usr/bin/env python
"""ms per estimate of this tree beside another checkout of tkc (the baseline), run back to back.

    git worktree add /tmp/base main      # or: mkdir /tmp/base && git archive main | tar -x -C /tmp/base
    python tools/bench_ab.py /tmp/base --repeats 3 --tasks gear block key text washer hexhead [-- overrides]

Runs ``tools/bench_estimate.py`` of each tree in turn (``A B A B ...``, each in its own process
with that tree's ``tkc`` and plugins first on the path), so that a drifting load affects both
alike, and prints per task and configuration the median over the repeats of each run's median
ms, and this tree's ratio to the baseline. Read the ratios on a loaded machine, not the ms.
The package ``tkc.conf`` (the config files) comes from the installed tree unless the baseline
has a ``tkc/conf`` link to its ``conf/``: both trees then share one set of configs.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def run_bench(tree: Path, tasks: list[str], images: int, extra: list[str]) -> dict[tuple[str, str], float]:
    """One ``bench_estimate.py`` run of ``tree``: ``{(task, configuration): median ms}``."""
    with tempfile.TemporaryDirectory() as tmp:  # a neutral working directory: no tree is on the path by accident
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree), str(tree / "plugins")]))
        out = subprocess.run([sys.executable, str(tree / "tools" / "bench_estimate.py"), "--tasks", *tasks,
                              "--images", str(images), *extra], cwd=tmp, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"bench_ab: tools/bench_estimate.py of {tree} failed: {out.stderr.strip().splitlines()[-1:]}")
    rows: dict[tuple[str, str], float] = {}
    for line in out.stdout.splitlines()[1:]:
        task, rest = line[:8].strip(), line[9:]
        name, nums = rest[:30].strip(), rest[30:].split()
        if task and nums:
            rows[(task, name)] = float(nums[0])
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("baseline", type=Path, help="another tkc checkout (its tkc/, plugins/, conf/, tools/)")
    ap.add_argument("--this", type=Path, default=HERE, help="the tree measured against the baseline (default: this one)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", nargs="+", default=["gear", "block", "key", "text", "washer", "hexhead"])
    ap.add_argument("--images", type=int, default=10)
    ap.add_argument("extra", nargs="*", help="overrides for both trees (after --)")
    a = ap.parse_args(argv)
    base = a.baseline.resolve()
    if not (base / "tools" / "bench_estimate.py").exists() or not (base / "tkc").is_dir():
        print(f"bench_ab: {base} is not a tkc checkout (no tkc/ and tools/bench_estimate.py); "
              f"give a worktree or an exported copy of the baseline commit", file=sys.stderr)
        return 2
    runs: dict[str, list[dict]] = {"baseline": [], "this": []}
    for r in range(a.repeats):
        for label, tree in (("baseline", base), ("this", a.this.resolve())):
            runs[label].append(run_bench(tree, a.tasks, a.images, a.extra))
            print(f"repeat {r + 1}/{a.repeats}: {label} done", file=sys.stderr, flush=True)
    print(f"{'task':<8} {'configuration':<30} {'baseline ms':>12} {'this ms':>9} {'ratio':>6}   (median of {a.repeats} runs' medians)")
    for key in runs["this"][0]:
        b = statistics.median(r[key] for r in runs["baseline"] if key in r) if key in runs["baseline"][0] else float("nan")
        t = statistics.median(r[key] for r in runs["this"])
        print(f"{key[0]:<8} {key[1]:<30} {b:>12.1f} {t:>9.1f} {t / b:>6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
