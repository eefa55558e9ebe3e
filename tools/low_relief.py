#!/usr/bin/env python
"""Write a smooth low relief as a height map (.npy, mm) for ``task=heightmap``: Gaussian bumps
0.05-0.15 mm high and 0.8-3 mm wide (2 sigma) on a 40 x 30 mm plate, 0.05 mm per pixel.

    python tools/low_relief.py low_relief.npy [--bumps 120] [--seed 11]
    tkc run task=heightmap task.object.path=low_relief.npy task.object.mm_per_px=0.05 descriptor=shape +experiment=stress seed=0
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def low_relief(bumps: int = 120, seed: int = 11, mm_per_px: float = 0.05, plate_mm: tuple[float, float] = (40.0, 30.0),
               height_mm: tuple[float, float] = (0.05, 0.15), width_mm: tuple[float, float] = (0.8, 3.0)) -> np.ndarray:
    """``[H, W]`` float32 heights (mm) of ``bumps`` Gaussian bumps at random places of the plate."""
    rng = np.random.default_rng(seed)
    w, h = int(round(plate_mm[0] / mm_per_px)), int(round(plate_mm[1] / mm_per_px))
    x = (np.arange(w) - (w - 1) / 2) * mm_per_px
    z = (np.arange(h) - (h - 1) / 2) * mm_per_px
    out = np.zeros((h, w))
    for _ in range(bumps):
        cx, cz = rng.uniform(-plate_mm[0] / 2, plate_mm[0] / 2), rng.uniform(-plate_mm[1] / 2, plate_mm[1] / 2)
        a, s = rng.uniform(*height_mm), rng.uniform(*width_mm) / 2
        out += a * np.exp(-((z[:, None] - cz) ** 2) / (2 * s * s)) * np.exp(-((x[None, :] - cx) ** 2) / (2 * s * s))
    return out.astype(np.float32)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out")
    p.add_argument("--bumps", type=int, default=120)
    p.add_argument("--seed", type=int, default=11)
    a = p.parse_args(argv)
    m = low_relief(a.bumps, a.seed)
    np.save(a.out, m)
    print(f"{a.out}: {m.shape[1]}x{m.shape[0]} px at 0.05 mm/px, heights 0..{m.max():.3f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
