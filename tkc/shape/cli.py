"""``tkc shape``: calibrate the gel from ball presses, reconstruct height and normals.

    tkc shape calibrate --ball-mm 6.31 --mm-per-px 0.0634 --background bg.png press*.png --out gel.json
    tkc shape calibrate --ball-mm 6.31 --mm-per-px 0.0634 --background bg.png a.png b.png@9.5 --out gel.json
    tkc shape reconstruct frame.png --background bg.png --calibration gel.json --out height.npy \\
        [--normals normals.npy] [--picture height.png]

A press written ``PATH@D`` was made with a ball of D mm (the others: --ball-mm). calibrate writes
the calibration (JSON) and a picture of the circles found (``<out>.circles.png``: green = used,
with the inner circle whose pixels are fitted; red = refused); a press it cannot use is named
with the reason. See docs/shape.md.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from tkc.cliargs import ArgumentParser
from tkc.errors import ConfigError
from tkc.fsutil import atomic_path, check_output_file

COMMANDS = ("calibrate", "reconstruct")


def _parser(prog: str) -> argparse.ArgumentParser:
    return ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                          see_help=False)


def _mm_per_px(text: str) -> tuple[float, float]:
    try:
        v = [float(x) for x in str(text).split(",")]
    except ValueError:
        v = []
    if len(v) == 1:
        v = v * 2
    if len(v) != 2 or not all(math.isfinite(x) and 0 < x < 10 for x in v):
        raise ConfigError(f"--mm-per-px {text!r} must be one positive number or two (u,v), e.g. 0.0634")
    return v[0], v[1]


def _press(spec: str, default_mm: float | None) -> tuple[Path, float]:
    path, _, d = spec.rpartition("@") if "@" in spec else (spec, "", "")
    if d:
        try:
            ball = float(d)
        except ValueError:
            raise ConfigError(f"press {spec!r}: the ball diameter after '@' must be a number of mm") from None
    elif default_mm is None:
        raise ConfigError(f"press {spec!r} has no ball diameter; give --ball-mm D or write it PATH@D")
    else:
        ball = default_mm
    if not (math.isfinite(ball) and 0.5 <= ball <= 100):
        raise ConfigError(f"press {spec!r}: a ball of {ball:g} mm is outside 0.5-100 mm")
    return Path(path), ball


def calibrate_main(argv: Sequence[str]) -> int:
    # import-inside: torch (through tkc.demo) and scipy load after the arguments are read
    from tkc.demo import read_image, write_image
    from tkc.shape.calibration import circles_picture, contact_sheet
    from tkc.shape.scale import calibrate

    p = _parser("tkc shape calibrate")
    p.add_argument("presses", nargs="+", metavar="PRESS.png[@D]", help="ball presses (PATH@D: a ball of D mm)")
    p.add_argument("--background", required=True, help="the no-contact frame of the same sensor")
    p.add_argument("--ball-mm", type=float, default=None, help="ball diameter (mm) of the presses without @D")
    p.add_argument("--mm-per-px", required=True, help="the sensor's scale, mm per pixel: one value or u,v")
    p.add_argument("--out", required=True, help="calibration file to write (JSON)")
    p.add_argument("--picture", default=None, help="picture of the circles found (default: <out>.circles.png)")
    p.add_argument("--balance", action="store_true",
                   help="weigh the presses' pixels by the inverse of their density over the image (presses near "
                        "a border count as much as the middle's; docs/shape.md)")
    p.add_argument("--model", default="poly", choices=("poly", "lut", "mlp"),
                   help="the colour -> slope model: poly (default), lut (a lookup table) or mlp (a small MLP); docs/shape.md")
    p.add_argument("--height-gain", action="store_true",
                   help="scale the slopes so that the presses' own reconstructed spheres have their ball's diameter "
                        "(the fit shrinks slopes; docs/shape.md)")
    a = p.parse_args(list(argv))
    mm = _mm_per_px(a.mm_per_px)
    out = Path(a.out)
    check_output_file(out, "calibration file")
    pic = Path(a.picture) if a.picture else out.with_suffix(".circles.png")
    bg = read_image(a.background)
    presses = []
    for spec in a.presses:
        path, ball = _press(spec, a.ball_mm)
        presses.append((path.name, read_image(path), ball))
    calib = calibrate(presses, bg, mm, balance=a.balance, model=a.model, height_gain=a.height_gain)
    pictures = [circles_picture(img, bg, r) for (_, img, _), r in zip(presses, calib.presses)]
    write_image(pic, contact_sheet(pictures))
    for r in calib.presses:
        if r.circle is not None:
            c = r.circle
            print(f"  {r.name}: ball {r.ball_mm:g} mm, contact at ({c.u:.1f}, {c.v:.1f}) px, radius {c.r:.1f} px = "
                  f"{c.r * math.sqrt(mm[0] * mm[1]):.2f} mm, depth {r.depth_mm:.3f} mm")
        else:
            print(f"  {r.name}: not used: the press {r.reason}")
    used = sum(r.circle is not None for r in calib.presses)
    calib.save(out)
    f = calib.fit
    print(f"used {used} of {len(calib.presses)} presses ({f['contact_samples']} contact pixels); slope residual RMS "
          f"{f['slope_rms_contact']:.3f} in the contact, {f['slope_rms_flat']:.3f} on the flat gel")
    if "height_gain" in f:
        print(f"height gain {calib.height_gain:.3f} from {f.get('height_gain_presses', 0)} presses wholly in view"
              + (f" ({f['height_gain_note']})" if "height_gain_note" in f else ""))
    print(f"wrote {out} and the circles found to {pic} (check them)")
    return 0


def reconstruct_main(argv: Sequence[str]) -> int:
    # import-inside: torch (through tkc.demo) and scipy load after the arguments are read
    from tkc.demo import read_image, write_image
    from tkc.shape import reconstruct
    from tkc.shape.calibration import Calibration
    from tkc.shape.picture import height_picture

    p = _parser("tkc shape reconstruct")
    p.add_argument("image", help="the frame to reconstruct")
    p.add_argument("--background", required=True, help="the no-contact frame of the same sensor")
    p.add_argument("--calibration", required=True, help="a file written by 'tkc shape calibrate'")
    p.add_argument("--out", required=True, help="height map to write (.npy, float32 HxW, mm, positive = pressed in)")
    p.add_argument("--normals", default=None, help="unit normals to write (.npy, float32 HxWx3)")
    p.add_argument("--picture", default=None, help="picture of the height map (default: <out>.png)")
    p.add_argument("--model", default=None, help="reconstruction model (tkc.reconstruction entry point; default poisson)")
    a = p.parse_args(list(argv))
    outs = [Path(a.out), *( [Path(a.normals)] if a.normals else [])]
    for o in outs:
        if o.suffix != ".npy":
            raise ConfigError(f"{str(o)!r}: height and normals are written as .npy files")
        check_output_file(o, "output file")
    calib = Calibration.load(a.calibration)
    img = read_image(a.image)
    bg = read_image(a.background)
    shape = reconstruct(img, bg, calib, using=a.model)
    with atomic_path(a.out) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, shape.height_mm)
    if a.normals:
        with atomic_path(a.normals) as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, shape.normals)
    pic = Path(a.picture) if a.picture else Path(a.out).with_suffix(".png")
    write_image(pic, height_picture(img, shape))
    print(f"press depth {shape.depth_mm:.3f} mm, contact area {shape.contact_area_mm2:.2f} mm^2; wrote {a.out}"
          + (f", {a.normals}" if a.normals else "") + f" and {pic}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    if argv[0] not in COMMANDS:
        raise ConfigError(f"tkc shape: unknown subcommand {argv[0]!r}; use one of: {', '.join(COMMANDS)}")
    return {"calibrate": calibrate_main, "reconstruct": reconstruct_main}[argv[0]](argv[1:])
