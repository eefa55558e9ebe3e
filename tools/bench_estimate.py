#!/usr/bin/env python
"""Cost and accuracy of one estimate: the default pipeline beside the same pipeline with kornia's
own dense-SIFT pooling (``descriptor.pooling=kornia``: the pipeline before the OpenCV pooling) and
the keypoint-only pipeline of round 1 (``pipeline.contact=false`` with kornia's pooling), on the
same simulated images, interleaved.

    python tools/bench_estimate.py --tasks gear block key --images 10 [extra overrides]

Prints per task: median / best ms per estimate (describe + match + solve [+ register + refine +
verify]), the median CPU time of this process per estimate (``time.process_time``: far less
sensitive than wall time to other processes on a loaded machine) and the median error, per configuration, and the default's ratios to the other two;
then two rows of the gel's shape on the same images: ``shape: reconstruct`` (tkc.shape.reconstruct,
one 240x320 frame: colour -> slopes -> Poisson) and ``shape: contact stats`` (what every run adds
per iteration: the background's drift, the reconstruction, press depth, area and tilt), with the
median press depth error (mm) against the simulator's press depth and their share of the estimate.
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
            shots.append((sensor.capture(), robot.true_offset(), robot.world.press_depth_mm))
    return cfg, demo, shots, ctx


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
    print(f"{'task':<8} {'configuration':<30} {'median ms':>10} {'best ms':>8} {'cpu ms':>7} {'median err mm':>14} {'kinds':>20}")
    for task in a.tasks:
        cfg0, demo, shots, ctx = scene(task, a.images, a.seed, a.extra)
        sift = cfg0["descriptor"]["name"] == "sift"
        configs = {"default": [], SLOW: ["descriptor.pooling=kornia"], ROUND1: ["pipeline.contact=false", "descriptor.pooling=kornia"]}
        if not sift:  # round 1 described the keypoints on three colour planes
            rgb = ["descriptor.channels=rgb"] if cfg0["descriptor"].get("channels") == "gray" else []
            configs = {"default": [], ROUND1: ["pipeline.contact=false", *rgb]}
        pipes = {}
        for name, ov in configs.items():
            from tkc.app import compose

            p = build_pipeline(compose("config", [f"task={task}", *a.extra, *ov]),
                               registry.BuildContext(task=cfg0["task"], calibration=demo.calibration))
            p.set_goal(demo)
            p.estimate(shots[0][0])  # warm-up
            pipes[name] = p
        times = {k: [] for k in pipes}
        cpu = {k: [] for k in pipes}
        errs = {k: [] for k in pipes}
        kinds = {k: {} for k in pipes}
        monitor = shape_monitor(ctx, demo)
        shape_ms: dict[str, list[float]] = {RECON: [], STATS: []}
        depth_err: list[float] = []
        for img, truth, depth in shots:  # interleaved: a drifting machine affects both alike
            if monitor is not None:
                from tkc.shape import reconstruct

                t0 = time.perf_counter()
                reconstruct(img, demo.background, monitor.calibration)
                shape_ms[RECON].append(1e3 * (time.perf_counter() - t0))
                t0 = time.perf_counter()
                stats, _ = monitor.measure(img, demo.background)
                shape_ms[STATS].append(1e3 * (time.perf_counter() - t0))
                depth_err.append(abs(stats.press_depth_mm - depth))
            for name, p in pipes.items():
                t0, c0 = time.perf_counter(), time.process_time()
                est = p.estimate(img)
                times[name].append(1e3 * (time.perf_counter() - t0))
                cpu[name].append(1e3 * (time.process_time() - c0))
                d = est.displacement
                errs[name].append(math.hypot(d.x_mm - truth.x_mm, d.z_mm - truth.z_mm))
                kinds[name][est.kind] = kinds[name].get(est.kind, 0) + 1
        meds = {name: statistics.median(t) for name, t in times.items()}
        for name in pipes:
            ks = ",".join(f"{k}:{v}" for k, v in sorted(kinds[name].items()))
            ratios = "".join(f"   x{meds[name] / meds[other]:.2f} of {label}" for other, label in
                             ((SLOW, "kornia pooling"), (ROUND1, "round 1")) if name == "default" and other in meds)
            print(f"{task:<8} {name:<30} {meds[name]:>10.1f} {min(times[name]):>8.1f} {statistics.median(cpu[name]):>7.1f} "
                  f"{statistics.median(errs[name]):>14.3f} {ks:>20}{ratios}")
        for name, t in shape_ms.items():
            if t:
                print(f"{task:<8} {name:<30} {statistics.median(t):>10.1f} {min(t):>8.1f} {'':>7} "
                      f"{statistics.median(depth_err):>14.3f} {'(press depth err)':>20}   "
                      f"x{statistics.median(t) / meds['default']:.2f} of the estimate")
    return 0


RECON = "shape: reconstruct"
STATS = "shape: contact stats"


def shape_monitor(ctx, demo):
    """The run's gel monitor (the simulator's own calibration), or None without one; warmed up."""
    from tkc.shape import contact_stats

    monitor, _ = contact_stats.for_run(True, ctx, demo, "sim")
    if monitor is not None:
        monitor.measure(demo.image, demo.background)
    return monitor


if __name__ == "__main__":
    sys.exit(main())
