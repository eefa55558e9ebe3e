#!/usr/bin/env python
"""The contact's tilt read from tilted simulated grasps (docs/shape.md, "What shape adds to every run").

Each object is pressed 0.5 mm at the demonstrated grasp, tilted 10 deg about x, then about z; the
frame is reconstructed with the run's own gel calibration (``tkc_sim.presses.sim_calibration`` of
the default optics) against its drift-corrected background, and the tilt is read as a run reads it
(``tkc.shape.contact_stats.stats_of``), beside the plane of the simulated gel itself.

    python tools/tilt_table.py                      # gear key washer block coin, 10 deg
    python tools/tilt_table.py --tasks gear --tilt 5
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

MM_PER_PX = (0.0634, 0.0634)
MIRROR = ((1.0, 0.0), (0.0, -1.0))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["gear", "key", "washer", "block", "coin"])
    p.add_argument("--tilt", type=float, default=10.0, help="degrees")
    p.add_argument("--seed", type=int, default=3)
    a = p.parse_args(argv)
    import torch

    from tkc.app import compose
    from tkc.geometry import SensorCalibration
    from tkc.shape import reconstruct
    from tkc.shape.contact_stats import drift_corrected, fit_tilt, stats_of
    from tkc_sim.objects import build_object
    from tkc_sim.optics import Renderer
    from tkc_sim.presses import sim_calibration
    from tkc_sim.world import SimWorld

    torch.set_num_threads(1)
    r = Renderer((240, 320), MM_PER_PX)
    calib = sim_calibration({"image_size": (240, 320), "mm_per_px": MM_PER_PX})
    rng = np.random.default_rng(a.seed)
    print("| object | true tilt (x, z) deg | read | the simulated gel's own plane |\n|---|---|---|---|")
    for task in a.tasks:
        for tilt in ((a.tilt, 0.0), (0.0, a.tilt)):
            world = SimWorld(build_object(compose("config", [f"task={task}"])["task"]["object"]),
                             SensorCalibration(mm_per_px=MM_PER_PX), rng)
            world.grasped, world.press_depth_mm, world.tilt_deg = True, 0.5, tilt
            ind = world.indentation_mm(2, r.margin_px)
            img, bg = r.render(ind, rng), r.render(torch.zeros_like(ind), rng)
            gel = r.gel_surface(ind).numpy()
            st = stats_of(reconstruct(img, drift_corrected(img, bg), calib), MIRROR)
            gx, gz = fit_tilt(gel, gel > 0.02, MM_PER_PX, MIRROR)
            print(f"| {task} | {tilt[0]:g}, {tilt[1]:g} | {st.tilt_x_deg:+.1f}, {st.tilt_z_deg:+.1f} | {gx:+.1f}, {gz:+.1f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
