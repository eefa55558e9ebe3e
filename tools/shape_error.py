#!/usr/bin/env python
"""Height error of tkc.shape's reconstruction over the simulator's objects, one markdown table.

The gel is calibrated on simulated ball presses (the same renderer, 4-8 mm balls), then each
object of the suite (conf/task/*.yaml) is pressed into the gel at the demonstrated grasp with
each press depth; the error is against the simulator's deformed gel (exact truth), inside the
contact (where the object indents the gel), there with the mean offset removed (a contact that
fills the view has no undeformed gel in view, so its level is unobservable), and over the frame.

    python tools/shape_error.py                         # every object, press depths 0.3 0.5 0.7 mm
    python tools/shape_error.py --tasks gear relief --depths 0.5
    python tools/shape_error.py --baseline ../main          # beside another checkout's numbers, same presses
    python tools/shape_error.py --model lut             # the gel calibrated with another colour -> slope model

``--baseline DIR`` runs DIR's own ``tools/shape_error.py`` (its tkc and plugins first on the path)
on the same tasks, depths and seed, and prints its RMS and max in the contact beside this checkout's.
The ``area x`` column is the reconstructed contact area over the area the object touches.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from object_suite import TASKS, markdown_table  # noqa: E402

MM_PER_PX = (0.0634, 0.0634)
#: (ball diameter mm, press depth mm, centre px) of the calibration presses.
CALIBRATION = [(6.0, 0.6, (120, 100)), (6.0, 0.9, (200, 140)), (4.0, 0.5, (90, 160)), (8.0, 1.0, (170, 120)),
               (6.0, 1.2, (230, 110)), (4.0, 0.8, (160, 80)), (5.0, 0.4, (150, 130)), (8.0, 0.6, (110, 120))]


def calibrate_sim(renderer, rng, **kw):
    from tkc.shape import calibrate
    from tkc_sim.presses import ball_press

    ps = [ball_press(renderer, d, depth, c, rng, new_capture=(i == 0)) for i, (d, depth, c) in enumerate(CALIBRATION)]
    bg = ps[0].background
    return bg, calibrate([(f"press{i}", p.image, d) for i, (p, (d, _, _)) in enumerate(zip(ps, CALIBRATION))], bg, MM_PER_PX, **kw)


def object_press(renderer, task: str, depth_mm: float, rng):
    """``(image, background, truth height, indentation)`` of a task's object at the demonstrated grasp."""
    import torch

    from tkc.app import compose
    from tkc.geometry import SensorCalibration
    from tkc_sim.objects import build_object
    from tkc_sim.world import SimWorld

    cfg = compose("config", [f"task={task}"])
    world = SimWorld(build_object(cfg["task"]["object"]), SensorCalibration(mm_per_px=MM_PER_PX), rng)
    world.grasped = True
    world.press_depth_mm = depth_mm
    ind = world.indentation_mm(2, renderer.margin_px)
    image = renderer.render(ind, rng)
    bg = renderer.render(torch.zeros_like(ind), rng)
    m = renderer.margin_px
    return image, bg, renderer.gel_surface(ind).numpy(), ind[m:m + renderer.h, m:m + renderer.w].numpy()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=TASKS)
    p.add_argument("--depths", nargs="+", type=float, default=[0.3, 0.5, 0.7])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", default=None, help="the calibration's model kind (poly, lut, mlp; default: calibrate's)")
    p.add_argument("--baseline", default=None, metavar="DIR", help="another checkout to compare with (its own tool)")
    a = p.parse_args(argv)
    import torch

    from tkc.shape import reconstruct
    from tkc.shape.metrics import height_errors_um
    from tkc_sim.optics import Renderer

    torch.set_num_threads(1)
    rng = np.random.default_rng(a.seed)
    r = Renderer((240, 320), MM_PER_PX)
    _, calib = calibrate_sim(r, rng, **({"model": a.model} if a.model else {}))
    rows = []
    for task in a.tasks:
        for depth in a.depths:
            image, bg, truth, ind = object_press(r, task, depth, rng)
            t = time.perf_counter()
            s = reconstruct(image, bg, calib)
            ms = 1e3 * (time.perf_counter() - t)
            contact = ind > 0
            rms_in, max_in = height_errors_um(s.height_mm, truth, contact)
            rms_all, max_all = height_errors_um(s.height_mm, truth)
            # the level of a contact that fills the view is unobservable (no undeformed gel in view):
            # the shape error with the mean offset over the contact removed
            off = float((s.height_mm - truth)[contact].mean()) if contact.any() else 0.0
            rms_rel, _ = height_errors_um(s.height_mm - off, truth, contact)
            rows.append({"object": task, "press mm": f"{depth:.2f}", "true peak mm": f"{truth.max():.3f}",
                         "peak mm": f"{s.depth_mm:.3f}", "contact %": f"{100 * contact.mean():.0f}",
                         "RMS µm (contact)": f"{rms_in:.1f}", "max µm (contact)": f"{max_in:.1f}",
                         "RMS µm (contact, offset removed)": f"{rms_rel:.1f}",
                         "area x": f"{s.contact_area_mm2 / max(contact.sum() * MM_PER_PX[0] * MM_PER_PX[1], 1e-9):.2f}",
                         "RMS µm (frame)": f"{rms_all:.1f}", "max µm (frame)": f"{max_all:.1f}", "ms": f"{ms:.0f}"})
    base = baseline_rows(a) if a.baseline else None
    if base is not None:
        for row in rows:
            b = base.get((row["object"], row["press mm"]), {})
            row["baseline RMS µm (contact)"] = b.get("RMS µm (contact)", "-")
            row["baseline max µm (contact)"] = b.get("max µm (contact)", "-")
    print(markdown_table(rows))
    rms = [float(x["RMS µm (contact)"]) for x in rows]
    print(f"\nover {len(rows)} presses: median contact RMS {np.median(rms):.1f} µm, worst {max(rms):.1f} µm")
    if base:
        old = [float(b["RMS µm (contact)"]) for b in base.values()]
        print(f"baseline {a.baseline}: median contact RMS {np.median(old):.1f} µm, worst {max(old):.1f} µm")
    return 0


def baseline_rows(a) -> dict:
    """``{(object, press mm): row}`` of the baseline checkout's own table (same tasks, depths, seed)."""
    root = Path(a.baseline).resolve()
    tool = root / "tools" / "shape_error.py"
    if not tool.is_file():
        sys.exit(f"shape_error.py: error: --baseline {a.baseline!r} has no tools/shape_error.py; give a tkc checkout")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(root / "plugins"), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, str(tool), "--tasks", *a.tasks, "--depths", *map(str, a.depths), "--seed", str(a.seed)]
    run = subprocess.run(cmd, env=env, cwd=root, capture_output=True, text=True)
    if run.returncode != 0:
        tail = (run.stderr.strip().splitlines() or ["no output"])[-1]
        sys.exit(f"shape_error.py: error: the baseline's tool failed in {a.baseline!r}: {tail}")
    lines = [ln for ln in run.stdout.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [dict(zip(head, (c.strip() for c in ln.strip("|").split("|")))) for ln in lines[2:]]
    return {(r["object"], r["press mm"]): r for r in rows}


if __name__ == "__main__":
    sys.exit(main())
