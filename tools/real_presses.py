#!/usr/bin/env python
"""Held-out sphere diameters on the real GelSight Mini ball presses (GelSLAM's 6.31 / 9.5 mm balls in
../shared/data/gelsight_mini/gelslam), as tests/tkc/shape/test_real_presses.py measures them: three
folds, each third of the presses held out once and the other two thirds calibrate; the algebraic
sphere fit above 30 % of the peak of each held-out press whose whole cap is in view.

    python tools/real_presses.py                          # poly, lut and mlp, balanced
    python tools/real_presses.py --models lut --no-balance
    python tools/real_presses.py --models poly --height-gain   # without and with the height gain
"""
from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GELSLAM = ROOT.parent / "shared" / "data" / "gelsight_mini" / "gelslam"
MM_PER_PX = (0.0634, 0.0634)


def presses(folder: Path):
    from tkc.demo import read_image

    files = sorted(folder.glob("ball*mm_*.png"), key=lambda f: (f.name.split("mm_")[0], int(re.search(r"_(\d+)", f.name)[1])))
    return [(f.name, read_image(f), float(re.search(r"ball([\d.]+)mm", f.name)[1])) for f in files]


def held_out_errors(model: str, balance: bool, folder: Path = GELSLAM, height_gain: bool = False) -> list[tuple[str, float]]:
    """``[(file, diameter / ball - 1)]`` over the three folds."""
    from tkc.demo import read_image
    from tkc.shape import calibrate, reconstruct
    from tkc.shape.calibration import in_view
    from tkc.shape.circles import find_circle
    from tkc.shape.metrics import fit_sphere

    bg = read_image(folder / "background.png")
    ps = presses(folder)
    out = []
    for fold in range(3):
        calib = calibrate([p for i, p in enumerate(ps) if i % 3 != fold], bg, MM_PER_PX, balance=balance, model=model,
                          height_gain=height_gain)
        for name, img, ball in (p for i, p in enumerate(ps) if i % 3 == fold):
            c, _ = find_circle(img, bg)
            if c is None or in_view(c, img.shape[:2]) < 0.99:
                continue
            d, _ = fit_sphere(reconstruct(img, bg, calib).height_mm, MM_PER_PX)
            out.append((name, d / ball - 1))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--models", nargs="+", default=["poly", "lut", "mlp"])
    p.add_argument("--no-balance", action="store_true")
    p.add_argument("--height-gain", action="store_true", help="each model also with the height gain (tkc.shape.scale), side by side")
    p.add_argument("--data", default=str(GELSLAM), help="folder of ball*mm_*.png presses and background.png")
    a = p.parse_args(argv)
    if not Path(a.data).is_dir():
        sys.exit(f"real_presses.py: error: no presses at {a.data!r}; give --data DIR")
    for m, gain in ((m, g) for m in a.models for g in ((False, True) if a.height_gain else (False,))):
        t = time.process_time()
        e = held_out_errors(m, not a.no_balance, Path(a.data), gain)
        err = np.array([v for _, v in e])
        print(f"{m}{' + height gain' if gain else ''}: {len(err)} held out, median |error| {100 * np.median(np.abs(err)):.1f} %, "
              f"{int((np.abs(err) < 0.05).sum())} within 5 %, worst {100 * err[np.argmax(np.abs(err))]:+.1f} % "
              f"({time.process_time() - t:.0f} s CPU)", flush=True)
        print("   " + " ".join(f"{n.removesuffix('.png')}:{100 * v:+.0f}" for n, v in e), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
