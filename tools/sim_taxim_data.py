"""Regenerate ``plugins/tkc_sim/data/`` from the PyPI package ``taxim`` (MIT).

Usage::

    pip download --no-deps taxim==1.4.1 -d /tmp/taxim && unzip -o /tmp/taxim/*.whl -d /tmp/taxim/unz
    python tools/sim_taxim_data.py /tmp/taxim/unz/taxim/calib/gelsight_mini

Writes, at the GelSight Mini adapter's 240x320:
  * ``gelsight_mini_taxim.npz``: the colour polynomials ``poly`` float32 ``[3 (R, G, B), 125, 125, 6]``
    (the package's ``grad_r``/``grad_b`` tables are stored swapped; this file is in true RGB order),
    the real no-contact frame ``background`` uint8 ``[240, 320, 3]`` RGB, and the scalar parameters
    of ``params.json`` converted to millimetres.
  * ``gelsight_mini_balls.npz``: the 24 real ball presses ``imgs`` uint8 ``[24, 240, 320, 3]`` RGB
    with their labelled ``center_px`` ``[24, 2]`` (u, v) and ``radius_px`` ``[24]`` at 240x320.
The package's ``gelmap.npy`` is a constant (a flat gel: 169.49 px = 5.0 mm everywhere) and its
shadow table is not used, so neither is copied.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np

OUT = Path(__file__).resolve().parents[1] / "plugins" / "tkc_sim" / "data"
H, W = 240, 320


def main(src: str) -> None:
    src_p = Path(src)
    params = json.loads((src_p / "params.json").read_text())
    sim, sensor = params["simulator"], params["sensor"]
    nh, nw, pixmm = int(sensor["h"]), int(sensor["w"]), float(sensor["pixmm"])
    poly = np.load(src_p / "polycalib.npz")
    # the package's own loader notes that grad_b and grad_r are switched in this file
    rgb = np.stack([poly["grad_b"], poly["grad_g"], poly["grad_r"]], 0).astype(np.float32)
    gel = np.load(src_p / "gelmap.npy")
    assert np.ptp(gel) == 0, "gel map is not flat any more: the renderer assumes a flat gel"
    pack = np.load(src_p / "dataPack.npz", allow_pickle=True)
    f0 = cv2.resize(pack["f0"], (W, H), interpolation=cv2.INTER_AREA)[..., ::-1]  # BGR -> RGB
    # *_rel values are fractions of the native width (first) / height (second): take the width one, in mm
    to_mm = lambda v: np.asarray(v[0], dtype=np.float64) * nw * pixmm  # noqa: E731
    np.savez_compressed(
        OUT / "gelsight_mini_taxim.npz",
        poly=rgb,
        background=np.ascontiguousarray(f0),
        native_size=np.array([nh, nw]),
        native_mm_per_px=np.float64(pixmm),
        pyramid_sigma_mm=to_mm(sim["deform_pyramid_sigma_rel"]),
        final_sigma_mm=to_mm(sim["deform_final_sigma_rel"]),
        background_sigma_mm=to_mm(sim["initial_frame_sigma_rel"]),
        background_mix=np.float64(sim["frame_mixing_percentage"]),
        background_diff_threshold=np.float64(sim["diff_threshold"]),
        contact_scale=np.float64(sim["contact_scale"]),
    )
    imgs = np.stack([cv2.resize(im, (W, H), interpolation=cv2.INTER_AREA)[..., ::-1] for im in pack["imgs"]])
    sx, sy = W / nw, H / nh
    c = pack["touch_center"].astype(np.float64)
    center = np.stack([(c[:, 0] + 0.5) * sx - 0.5, (c[:, 1] + 0.5) * sy - 0.5], 1)
    np.savez_compressed(
        OUT / "gelsight_mini_balls.npz",
        imgs=np.ascontiguousarray(imgs),
        center_px=center,
        radius_px=pack["touch_radius"].astype(np.float64) * sx,
    )
    for f in sorted(OUT.glob("*.npz")):
        print(f"{f.name}: {f.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/taxim/unz/taxim/calib/gelsight_mini")
