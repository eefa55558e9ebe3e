#!/usr/bin/env python
"""Held-out objects: parts no default was chosen on, as height maps, through the closed loop with
the default configuration (``task=heightmap``), one table. A check that tkc generalises: every
object either converges or ends ambiguous / refused with a reason, never converged off.

    python tools/holdout_objects.py --out holdout --seeds 10                 # +experiment=stress
    python tools/holdout_objects.py --out holdout --objects studs knurl -- pipeline.repeats=false

Objects (written as .npy height maps, mm, 0.05 mm/px, 44 x 34 mm, under OUT/maps):
  studs      round studs 4.8 mm on an 8 mm lattice, off-centre (ambiguous one period away)
  knurl      a diamond knurl, 1 mm pitch (ambiguous)
  wave       smooth straight waves, 3 mm period (ambiguous along them)
  qr         random 1 mm squares, 0.3 mm high
  hexnut     a hex nut's face: 17 mm across flats, 9 mm bore
  screw      a domed screw head with a cross slot
  scratches  a plate with a few thin scratches and shallow dents
  bar        a flat bar 20 mm wide: its two straight long edges near the view's borders leave z free
  washer     a flat washer (annulus 5.5 / 13 mm): x and z are fixed, the rotation is not (theta free)
  slanted    straight bars of random widths 6 degrees off the image axes (free along the bars)
  hexhead    a flat hexagonal head with raised lettering (the contact grows with the press)
  finegear   a spur gear face, 36 teeth (10 degrees apart: one tooth turns it into itself inside the
             rotation prior): x and z are fixed, the rotation only up to a tooth
  peg        the flat end of a round peg, 12 mm, chamfered: x and z are fixed, the rotation is not
  notched    a washer with one notch in its rim: the notch fixes the rotation
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from object_suite import markdown_table, outcome, run_one  # noqa: E402

MM_PER_PX = 0.05
AMBIGUOUS = {"studs", "knurl", "wave", "bar", "slanted"}
SYMMETRIC = {"washer", "peg", "finegear"}  #: theta is free: converged in x, z with theta reported free, or ambiguous


def height_maps(seed: int = 11) -> dict[str, np.ndarray]:
    """The held-out objects' height maps ``[680, 880]`` (mm; the contact face is the maximum)."""
    h_px, w_px = 680, 880
    v, u = np.mgrid[0:h_px, 0:w_px]
    x, z = (u - w_px / 2) * MM_PER_PX, -(v - h_px / 2) * MM_PER_PX
    rng = np.random.default_rng(seed)
    maps: dict[str, np.ndarray] = {}
    studs = np.zeros((h_px, w_px))
    for cx in np.arange(-16, 16.1, 8):
        for cz in np.arange(-12, 12.1, 8):
            studs = np.maximum(studs, np.where(np.hypot(x - cx - 4, z - cz - 4) < 2.4, 1.7, 0.0))
    maps["studs"] = cv2.GaussianBlur(studs, (0, 0), 1.5)
    a, b = np.abs((x + z) % 1.0 - 0.5), np.abs((x - z) % 1.0 - 0.5)
    maps["knurl"] = -0.6 * np.maximum(a, b)
    maps["wave"] = 0.15 * np.cos(2 * np.pi * x / 3.0)
    cells = rng.random((int(h_px * MM_PER_PX) + 2, int(w_px * MM_PER_PX) + 2)) > 0.5
    iq, iu = (v * MM_PER_PX).astype(int), (u * MM_PER_PX).astype(int)
    maps["qr"] = cv2.GaussianBlur(np.where(cells[iq, iu], 0.3, 0.0), (0, 0), 1.0)
    ang, r = np.arctan2(z, x), np.hypot(x, z)
    across = 8.5 / np.cos(((ang + np.pi / 6) % (np.pi / 3)) - np.pi / 6)
    maps["hexnut"] = cv2.GaussianBlur(np.where((r < across) & (r > 4.5), 0.0, -2.0), (0, 0), 2.0)
    dome = np.where(r < 7, -0.02 * r ** 2, -3.0)
    slot = ((np.abs(x) < 0.6) | (np.abs(z) < 0.6)) & (r < 5.5)
    maps["screw"] = cv2.GaussianBlur(np.where(slot, dome - 1.0, dome), (0, 0), 1.0)
    plate = np.zeros((h_px, w_px))
    for _ in range(12):
        p0 = (int(rng.uniform(0, w_px)), int(rng.uniform(0, h_px)))
        p1 = (int(rng.uniform(0, w_px)), int(rng.uniform(0, h_px)))
        cv2.line(plate, p0, p1, -0.08, thickness=int(rng.integers(2, 5)))
    for _ in range(6):
        cv2.circle(plate, (int(rng.uniform(0, w_px)), int(rng.uniform(0, h_px))), int(rng.uniform(10, 30)), -0.15, -1)
    maps["scratches"] = cv2.GaussianBlur(plate, (0, 0), 1.0)
    maps["bar"] = np.where(np.abs(x) < 10.0, 0.0, -2.0)
    maps["washer"] = cv2.GaussianBlur(np.where((r < 6.5) & (r > 2.75), 0.0, -1.5), (0, 0), 1.5)
    t = np.radians(6.0)
    across = x * np.cos(t) + z * np.sin(t)  # the bars run along (-sin t, cos t): 6 deg off the z axis
    edges = np.cumsum(rng.uniform(0.6, 2.5, 40)) - 30.0
    inside = (np.searchsorted(edges, across) % 2) == 1
    maps["slanted"] = cv2.GaussianBlur(np.where(inside, 0.0, -0.5), (0, 0), 1.0)
    hexface = np.where(r < 6.5 / np.cos(((ang + np.pi / 6) % (np.pi / 3)) - np.pi / 6), -0.45, -3.0)
    from tkc_sim.objects import text_height_map

    letters = text_height_map("M8 10.9", 2.2, MM_PER_PX, 0.45, (w_px * MM_PER_PX, h_px * MM_PER_PX), 0.35)
    maps["hexhead"] = cv2.GaussianBlur(np.where(hexface > -1.0, np.maximum(hexface, letters[:h_px, :w_px]), hexface),
                                       (0, 0), 1.0)
    teeth = 6.6 + 0.6 * np.clip(2.5 * np.cos(36 * ang), -1.0, 1.0)  # 36 teeth, flattened tips and roots
    maps["finegear"] = cv2.GaussianBlur(np.where((r < teeth) & (r > 2.0), 0.0, -1.5), (0, 0), 1.0)
    maps["peg"] = np.clip(-0.8 * (r - 5.4), -1.5, 0.0).astype(np.float64)  # a 0.6 mm chamfer round a 10.8 mm face
    notch = (np.abs(ang - np.pi / 5) < 0.12) & (r > 5.0)
    maps["notched"] = cv2.GaussianBlur(np.where((r < 6.5) & (r > 2.75) & ~notch, 0.0, -1.5), (0, 0), 1.5)
    return {k: m.astype(np.float32) for k, m in maps.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="holdout")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--protocol", default="stress", help="experiment preset (conf/experiment), '' for the defaults")
    ap.add_argument("--objects", nargs="+", default=None, help="a subset of the objects (default: all)")
    ap.add_argument("extra", nargs="*", help="config overrides for every run (after --)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    (out / "maps").mkdir(parents=True, exist_ok=True)
    maps = height_maps()
    names = a.objects or list(maps)
    unknown = sorted(set(names) - set(maps))
    if unknown:
        print(f"holdout_objects: unknown object(s) {', '.join(unknown)}; available: {', '.join(maps)}", file=sys.stderr)
        return 2
    rows = []
    for name in names:
        path = out / "maps" / f"{name}.npy"
        np.save(path, maps[name])
        extra = [f"task.object.path={path.resolve()}", f"task.object.mm_per_px={MM_PER_PX}", *a.extra]
        t0, c = time.perf_counter(), Counter()
        for seed in range(a.seeds):
            c[outcome(run_one("heightmap", seed, a.protocol or None, extra, out / name))] += 1
        ok = c["success"] + (c["theta_free"] if name in SYMMETRIC else 0)  # a symmetric part: x, z with theta free
        rows.append({"object": name, "ambiguous_object": name in AMBIGUOUS, "symmetric": name in SYMMETRIC, "runs": a.seeds,
                     "success_%": round(100 * ok / a.seeds, 1), "theta_free": c["theta_free"],
                     "false_convergence": c["false_convergence"],
                     "ambiguous": c["ambiguous"], "refused": c["refused"], "bound": c["bound"],
                     "max_iters": c["max_iters"], "error": c["error"], "wall_s": round(time.perf_counter() - t0, 1)})
        print(json.dumps(rows[-1]), flush=True)
    table = markdown_table(rows)
    (out / "table.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    from tkc.errors import TkcError

    try:
        sys.exit(main())
    except TkcError as e:
        print(f"holdout_objects: {e}", file=sys.stderr)
        sys.exit(2)
