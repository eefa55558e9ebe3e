#!/usr/bin/env python
"""The paper's offline protocol (Sec. V-A, eq. (1)) in the simulator, for every offline
configuration, in one table.

For each task (gear, block): a dataset of N grasps at offsets uniform in +-5 mm in x and z
(theta 0, as in the paper), then ``tkc eval`` sweeps of
    descriptor in {sift, ncc} x correspondence=argmax x solver in {two_point, rigid}
    descriptor=ncc (unused) x correspondence=ecc (image registration) x solver in {two_point, rigid}
    descriptor in {sift, ncc} x argmax x solver in {rigid, ransac} with 8 extra proposed keypoints
merged into OUT/table.md and OUT/table.csv (plus errors.png and per-job folders).

    python tools/paper_protocol_table.py --out protocol --trials 200 [--tasks gear block] [--jobs 2]

Reuses existing datasets in OUT/datasets/<task> (delete them to regenerate) and the matches cache
in OUT/.tkc-cache, so a rerun only re-scores. Extra arguments are passed to every tkc eval sweep
(e.g. pipeline.extra_keypoints=8).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SWEEPS = {
    # the paper's K = 2 (the task's two keypoints only, no proposed extras)
    "keypoints": ["descriptor=sift,ncc", "correspondence=argmax", "solver=two_point,rigid",
                  "++task.pipeline.extra_keypoints=0"],
    "registration": ["descriptor=ncc", "correspondence=ecc", "solver=two_point,rigid",
                     "++task.pipeline.extra_keypoints=0"],
    # with K = 2, rigid and two_point are the same estimate; the solvers differ once more
    # keypoints are matched (the demonstration's 2 + 8 proposed distinctive ones)
    "more_keypoints": ["descriptor=sift,ncc", "correspondence=argmax", "solver=rigid,ransac",
                       "++task.pipeline.extra_keypoints=8"],
}


def main(argv: list[str] | None = None) -> int:
    from tkc.cli import main as tkc
    from tkc.eval.dataset import read_dataset
    from tkc.eval.table import write_tables

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="protocol")
    p.add_argument("--trials", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", nargs="+", default=["gear", "block"])
    p.add_argument("--jobs", type=int, default=1, help="> 1: hydra-joblib-launcher with this many workers")
    a, extra = p.parse_known_args(argv)
    out = Path(a.out).resolve()
    data = out / "datasets"
    t0 = time.perf_counter()
    for task in a.tasks:
        ds = data / task
        if (ds / "dataset.json").is_file():
            print(f"[protocol] reusing {ds} ({len(read_dataset(ds))} trials)")
            continue
        rc = tkc(["dataset", str(ds), "--task", task, "--trials", str(a.trials), "--seed", str(a.seed)])
        if rc:
            return rc
    print(f"[protocol] datasets ready after {time.perf_counter() - t0:.0f} s")
    launcher = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={a.jobs}"] if a.jobs > 1 else []
    sweep_dirs = []
    for name, sweep in SWEEPS.items():
        d = out / "sweeps" / name
        rc = tkc(["eval", "-m", *launcher, f"task={','.join(a.tasks)}", f"dataset={data}/${{task.name}}", *sweep,
                  f"eval.cache_dir={out / '.tkc-cache'}", f"hydra.sweep.dir={d}", *extra])
        if rc:
            print(f"[protocol] sweep {name} had failures (exit {rc}); see {d}", file=sys.stderr)
        sweep_dirs.append(d)
    res = write_tables(sweep_dirs, out)
    meta = {task: json.loads((data / task / "dataset.json").read_text()) for task in a.tasks}
    renderer = {t: m.get("renderer", {}) for t, m in meta.items()}
    (out / "protocol.json").write_text(json.dumps({"trials": a.trials, "seed": a.seed, "tasks": a.tasks,
                                                   "extra_overrides": extra, "renderer": renderer,
                                                   "wall_s": round(time.perf_counter() - t0, 1)}, indent=2))
    md = (out / "table.md").read_text()
    r0 = next(iter(renderer.values()), {})
    (out / "table.md").write_text(md + f"\n{a.trials} trials per task, offsets uniform in +-5 mm (x, z), theta 0, "
                                  f"seed {a.seed}; renderer {r0.get('renderer', '?')} ({r0.get('sim_commit', '?')}).\n")
    print(res["markdown"])
    print(f"[protocol] {out / 'table.md'} ({res['jobs']} jobs, {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
