#!/usr/bin/env python
"""Cost and accuracy of one estimate: the default pipeline beside the same pipeline with kornia's
own dense-SIFT pooling (``descriptor.pooling=kornia``: the pipeline before the OpenCV pooling) and
the keypoint-only pipeline of round 1 (``pipeline.contact=false`` with kornia's pooling), on the
same simulated images, interleaved.

    python tools/bench_estimate.py --tasks gear block key --images 10 [extra overrides]

Prints per task: median / best ms per estimate (describe + match + solve [+ register + refine +
verify]) and the median error, per configuration, the default's ratios to the other two, and the
median ms of each stage the estimate times itself (describe_match, solve, contact).
With a descriptor other than SIFT selected (an extra override) the kornia-pooling rows are skipped.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

import numpy as np


SLOW = "default, kornia pooling"
ROUND1 = "keypoints only (round 1)"


def scene(task: str, n: int, seed: int, extra: list[str]):
    from tkc.app import build_context, build_rig, compose, obtain_demo, settings_of
    from tkc.types import Pose2D

    cfg = compose("config", [f"task={task}", f"seed={seed}", *extra])
    settings = settings_of(cfg)  # checked once
    ctx = build_context(settings, ".")
    calib = ctx.calibration
    sensor, robot = build_rig(settings, ctx)
    rng = np.random.default_rng(seed)
    with sensor, robot:
        demo = obtain_demo(settings.task, sensor, robot, calib)
        shots = []
        for _ in range(n):
            robot.release()
            robot.world.offset = Pose2D(*rng.uniform(-5, 5, 2), rng.uniform(-3, 3))
            robot.grasp(0.0)
            shots.append((sensor.capture(), robot.true_offset()))
    return cfg, demo, shots


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["gear", "block", "key", "text"])
    ap.add_argument("--images", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("extra", nargs="*", help="overrides for both configurations")
    a = ap.parse_args(argv)
    from tkc import registry
    from tkc.pipeline import build_pipeline

    import torch

    torch.set_num_threads(1)
    print(f"{'task':<8} {'configuration':<30} {'median ms':>10} {'best ms':>8} {'median err mm':>14} {'kinds':>20}")
    for task in a.tasks:
        cfg0, demo, shots = scene(task, a.images, a.seed, a.extra)
        sift = cfg0["descriptor"]["name"] == "sift"
        configs = {"default": [], SLOW: ["descriptor.pooling=kornia"], ROUND1: ["pipeline.contact=false", "descriptor.pooling=kornia"]}
        if not sift:
            configs = {"default": [], ROUND1: ["pipeline.contact=false"]}
        pipes = {}
        for name, ov in configs.items():
            from tkc.app import compose

            p = build_pipeline(compose("config", [f"task={task}", *a.extra, *ov]),
                               registry.BuildContext(task=cfg0["task"], calibration=demo.calibration))
            p.set_goal(demo)
            p.estimate(shots[0][0])  # warm-up
            pipes[name] = p
        times = {k: [] for k in pipes}
        errs = {k: [] for k in pipes}
        kinds = {k: {} for k in pipes}
        stages = {k: {} for k in pipes}  # the estimate's own timings_s: describe_match, solve, contact
        for img, truth in shots:  # interleaved: a drifting machine affects both alike
            for name, p in pipes.items():
                t0 = time.perf_counter()
                est = p.estimate(img)
                times[name].append(1e3 * (time.perf_counter() - t0))
                d = est.displacement
                errs[name].append(math.hypot(d.x_mm - truth.x_mm, d.z_mm - truth.z_mm))
                kinds[name][est.kind] = kinds[name].get(est.kind, 0) + 1
                for stage, sec in (est.timings_s or {}).items():
                    stages[name].setdefault(stage, []).append(1e3 * sec)
        meds = {name: statistics.median(t) for name, t in times.items()}
        for name in pipes:
            ks = ",".join(f"{k}:{v}" for k, v in sorted(kinds[name].items()))
            ratios = "".join(f"   x{meds[name] / meds[other]:.2f} of {label}" for other, label in
                             ((SLOW, "kornia pooling"), (ROUND1, "round 1")) if name == "default" and other in meds)
            parts = " ".join(f"{k} {statistics.median(v):.1f}" for k, v in stages[name].items())
            print(f"{task:<8} {name:<30} {meds[name]:>10.1f} {min(times[name]):>8.1f} "
                  f"{statistics.median(errs[name]):>14.3f} {ks:>20}{ratios}   [median ms: {parts}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
