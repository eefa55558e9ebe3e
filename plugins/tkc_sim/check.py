"""Realism check of the simulated GelSight Mini against real images (``tkc sim-check``).

1. Renders the 24 real calibration ball presses shipped with the Taxim calibration at their
   labelled centres and radii and compares them with the real frames: per-pixel mean absolute
   error (whole frame and contact region), contact colour ranges, correlation of the colour
   changes; baselines: the bare background (no contact model) and the raw Taxim table.
2. Compares the simulated background, noise and contact statistics with real Mini images
   (``--real``, default ``../shared/data/gelsight_mini``; skipped when absent).
3. Measures the cost per frame (single-thread CPU time, so other jobs do not count; wall time too).
Prints the numbers, writes a PNG of real and simulated side by side (``--out``) and, with
``--json``, the metrics. The documented bounds are in ``BOUNDS`` (docs/simulator.md).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from tkc.cliargs import ArgumentParser, positive_float, positive_int
from tkc.errors import InputError
from tkc.fsutil import check_output_file
from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext
from tkc.types import Pose2D
from tkc_sim.optics import DATA, Renderer
from tkc_sim.robot import SimRobot
from tkc_sim.sensor import SimSensor

BALLS_FILE = DATA / "gelsight_mini_balls.npz"
CALIB_MM_PER_PX = 0.0295 * 640 / 320  # the calibration frames' scale at 240x320
BALL_RADIUS_MM = 2.0  # Taxim's calibration uses a ~4 mm sphere

#: name -> (low, high): the documented bounds the test suite enforces.
BOUNDS: dict[str, tuple[float, float]] = {
    "balls.mae_frame": (0.0, 3.0),
    "balls.mae_contact": (0.0, 13.0),
    "balls.mae_contact_vs_background": (0.0, 0.65),
    "balls.corr_contact": (0.7, 1.0),
    "balls.flat_offset": (0.0, 1.0),
    "noise.frame_std": (0.7, 1.1),
    "noise.capture_std": (1.6, 3.0),
    "background.centre_err": (0.0, 12.0),
    "background.corner_err": (0.0, 12.0),
    "cost.render_ms": (0.0, 50.0),
    "cost.capture_ms": (0.0, 50.0),
}


def sphere_indentation(h: int, w: int, center_px: tuple[float, float], contact_radius_px: float,
                       mm_per_px: float, ball_radius_mm: float) -> np.ndarray:
    """Indentation ``[H, W]`` mm of a sphere pressed until its contact circle has the given radius."""
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    r = np.hypot(uu - center_px[0], vv - center_px[1]) * mm_per_px
    a = min(contact_radius_px * mm_per_px, ball_radius_mm * 0.999)
    depth = ball_radius_mm - np.sqrt(ball_radius_mm**2 - a**2)
    cap = ball_radius_mm - np.sqrt(np.clip(ball_radius_mm**2 - r**2, 0, None))
    return np.where(r < ball_radius_mm, np.clip(depth - cap, 0, None), 0.0)


def ball_metrics(ball_radius_mm: float = BALL_RADIUS_MM, keep: int = 4, every: int = 1) -> tuple[dict[str, float], list[np.ndarray]]:
    """Metrics of the real ball presses (every ``every``-th of 24) vs their renderings; and ``keep`` picture rows.

    Variants from the same rendering: ``raw`` = without the flat-gel reference (the table as
    Taxim applies it), ``unswapped`` = red and blue tables in the package file's order.
    """
    d = np.load(BALLS_FILE)
    idx = list(range(0, len(d["imgs"]), max(1, int(every))))
    imgs, centers, radii = d["imgs"][idx], d["center_px"][idx], d["radius_px"][idx]
    h, w = imgs.shape[1:3]
    ours = Renderer((h, w), (CALIB_MM_PER_PX, CALIB_MM_PER_PX))
    bg = ours.background.numpy()
    vv, uu = np.mgrid[0:h, 0:w]
    acc: dict[str, list[float]] = {k: [] for k in ("mae_frame", "mae_contact", "mae_contact_background",
                                                    "mae_contact_raw", "mae_frame_raw", "mae_contact_unswapped",
                                                    "corr_contact", "flat_offset")}
    ranges_real, ranges_sim, rows = [], [], []
    for i in range(len(imgs)):
        ind = torch.from_numpy(sphere_indentation(h, w, tuple(centers[i]), radii[i], CALIB_MM_PER_PX, ball_radius_mm)).float()
        idx = ours.bins(ind)
        diff = ours._lookup(idx).numpy()
        sim = np.clip(bg + diff, 0, 255)
        sim_raw = np.clip(bg + ours._lookup(idx, ours.poly_raw).numpy(), 0, 255)
        sim_unswapped = np.clip(bg + diff[..., ::-1], 0, 255)
        real = imgs[i].astype(np.float64)
        rad = np.hypot(uu - centers[i][0], vv - centers[i][1])
        roi, far = rad < 1.5 * radii[i], rad > 3.0 * radii[i]
        e = np.abs(sim - real)
        acc["mae_frame"].append(e.mean())
        acc["mae_contact"].append(e[roi].mean())
        acc["mae_contact_background"].append(np.abs(bg - real)[roi].mean())
        acc["mae_contact_raw"].append(np.abs(sim_raw - real)[roi].mean())
        acc["mae_frame_raw"].append(np.abs(sim_raw - real).mean())
        acc["mae_contact_unswapped"].append(np.abs(sim_unswapped - real)[roi].mean())
        dr, ds = (real - bg)[roi], (sim - bg)[roi]
        acc["corr_contact"].append(float(np.corrcoef(dr.ravel(), ds.ravel())[0, 1]))
        acc["flat_offset"].append(float(np.abs((sim - real)[far].mean(0)).max()))
        ranges_real.append(np.percentile(dr, [1, 99], axis=0))
        ranges_sim.append(np.percentile(ds, [1, 99], axis=0))
        if len(rows) < keep and i % max(1, len(imgs) // keep) == 0:
            err = np.clip(np.abs(sim - real) * 4, 0, 255)
            rows.append(np.concatenate([real, sim, err], 1).astype(np.uint8))
    m = {f"balls.{k}": float(np.mean(v)) for k, v in acc.items()}
    m["balls.mae_contact_vs_background"] = m["balls.mae_contact"] / m["balls.mae_contact_background"]
    rr, rs = np.mean(ranges_real, 0), np.mean(ranges_sim, 0)  # [2, 3]
    for c, ch in enumerate("RGB"):
        m[f"balls.range_real_{ch}"] = (float(rr[0, c]), float(rr[1, c]))
        m[f"balls.range_sim_{ch}"] = (float(rs[0, c]), float(rs[1, c]))
    return m, rows


def _frame_stats(img: np.ndarray) -> dict[str, Any]:
    f = img.astype(np.float64)
    h, w = f.shape[:2]
    c = f[int(h * 0.4): int(h * 0.6), int(w * 0.4): int(w * 0.6)].reshape(-1, 3).mean(0)
    k = max(4, h // 12)
    corners = np.concatenate([f[:k, :k], f[:k, -k:], f[-k:, :k], f[-k:, -k:]]).reshape(-1, 3).mean(0)
    smooth = cv2.GaussianBlur(f, (0, 0), 3)
    return {"centre": c, "corners": corners, "range": np.percentile(f.reshape(-1, 3), 99, 0) - np.percentile(f.reshape(-1, 3), 1, 0),
            "texture_std": float((f - smooth)[8:-8, 8:-8].std())}


def find_real_dir(explicit: str | None = None) -> Path | None:
    """The folder of real Mini images: ``explicit``, or ``shared/data/gelsight_mini`` above the cwd or this file."""
    if explicit:
        return Path(explicit) if Path(explicit).is_dir() else None
    for base in [Path.cwd(), *Path.cwd().parents, *Path(__file__).resolve().parents]:
        p = base / "shared" / "data" / "gelsight_mini"
        if p.is_dir():
            return p
    return None


def sensor_metrics(real_dir: Path | None) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Background, noise and contact statistics of the simulated 240x320 sensor (and of real images)."""
    r = Renderer((240, 320), (0.0634, 0.0634))
    rng = np.random.default_rng(0)
    zero = torch.zeros(240, 320)
    r.new_capture(rng)
    a, b = r.render(zero, rng).astype(np.float64), r.render(zero, rng).astype(np.float64)
    r.new_capture(rng)
    c = r.render(zero, rng).astype(np.float64)
    m: dict[str, Any] = {
        "noise.frame_std": float((a - b).std() / np.sqrt(2)),
        "noise.capture_std": float((a - c).std()),
    }
    sim_stats = _frame_stats(a)
    real_bg = cv2.resize(np.load(DATA / "gelsight_mini_taxim.npz")["background"], (320, 240))
    real_stats = _frame_stats(real_bg)
    m["background.sim"] = {k: np.round(v, 1).tolist() if isinstance(v, np.ndarray) else round(v, 2) for k, v in sim_stats.items()}
    m["background.real_taxim"] = {k: np.round(v, 1).tolist() if isinstance(v, np.ndarray) else round(v, 2) for k, v in real_stats.items()}
    m["background.centre_err"] = float(np.abs(sim_stats["centre"] - real_stats["centre"]).max())
    m["background.corner_err"] = float(np.abs(sim_stats["corners"] - real_stats["corners"]).max())
    pics = [np.concatenate([real_bg, a.astype(np.uint8)], 1)]
    # a simulated 6.31 mm ball at 0.6 mm depth, for the contact-range comparison with gelslam's real ones
    ind = torch.from_numpy(sphere_indentation(240, 320, (159.5, 119.5), np.sqrt(2 * 3.155 * 0.6 - 0.36) / 0.0634, 0.0634, 3.155)).float()
    ds = r.contact_diff(ind).numpy()
    m["contact.sim_ball6.31_p1_p99"] = np.round(np.percentile(ds.reshape(-1, 3), [1, 99], 0).T, 1).tolist()
    if real_dir is not None:
        for name in ("gelslam/background.png", "normalflow/background.png"):
            p = real_dir / name
            if p.is_file():
                img = cv2.imread(str(p))[..., ::-1]
                st = _frame_stats(img)
                m[f"background.real_{name.split('/')[0]}"] = {k: np.round(v, 1).tolist() if isinstance(v, np.ndarray) else round(v, 2) for k, v in st.items()}
        bgp = real_dir / "gelslam" / "background.png"
        if bgp.is_file():
            bg = cv2.imread(str(bgp))[..., ::-1].astype(np.float64)
            lo, hi = [], []
            for p in sorted((real_dir / "gelslam").glob("ball*.png")):
                dr = cv2.imread(str(p))[..., ::-1].astype(np.float64) - bg
                q = np.percentile(dr.reshape(-1, 3), [0.1, 99.9], 0)
                lo.append(q[0]), hi.append(q[1])
            if lo:
                m["contact.real_gelslam_p0.1_p99.9"] = np.round(np.stack([np.min(lo, 0), np.max(hi, 0)], 1), 1).tolist()
    return m, pics


def _median_ms(fn: Any, n: int, clock: Any) -> float:
    """Median milliseconds of ``n`` calls of ``fn()`` (after one warm-up) by ``clock``."""
    fn()
    ts = []
    for _ in range(n):
        t = clock()
        fn()
        ts.append(clock() - t)
    return 1e3 * float(np.median(ts))


def cpu_ms(fn: Any, n: int = 10) -> float:
    """Median single-thread CPU milliseconds of ``fn()`` (robust to other jobs on the machine)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _median_ms(fn, n, time.thread_time)
    finally:
        torch.set_num_threads(threads)


def wall_ms(fn: Any, n: int = 10) -> float:
    """Median wall-clock milliseconds of ``fn()`` with torch's default threads."""
    return _median_ms(fn, n, time.perf_counter)


def cost_metrics(n: int = 10) -> tuple[dict[str, float], list[np.ndarray]]:
    """Milliseconds per frame: the optics (``render``) and a full ``SimSensor.capture`` (object
    sampling + optics), as single-thread CPU time and as wall time; plus a picture per object."""
    m: dict[str, float] = {}
    pics = []
    for kind in ("block", "gear", "key", "text"):
        ctx = BuildContext(task={"name": kind, "object": {"kind": kind}}, seed=0, calibration=SensorCalibration())
        sensor, robot = SimSensor(ctx), SimRobot(ctx)
        robot.go_to_demonstration()
        img = sensor.capture()
        ind = sensor.world.indentation_mm(sensor.supersample, sensor.renderer.margin_px)
        rng = np.random.default_rng(0)
        m[f"cost.render_cpu_ms_{kind}"] = cpu_ms(lambda: sensor.renderer.render(ind, rng), n)
        m[f"cost.capture_cpu_ms_{kind}"] = cpu_ms(sensor.capture, n)
        m[f"cost.capture_wall_ms_{kind}"] = wall_ms(sensor.capture, n)
        robot.release()
        robot.move_relative(Pose2D(2.5, -1.5, 4.0))
        robot.grasp(0.0)
        pics.append(np.concatenate([img, sensor.capture()], 1))
    m["cost.render_ms"] = max(v for k, v in m.items() if k.startswith("cost.render_cpu_ms_"))
    m["cost.capture_ms"] = max(v for k, v in m.items() if k.startswith("cost.capture_cpu_ms_"))
    m["cost.load_avg_1min"] = float(__import__("os").getloadavg()[0])
    return m, pics


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = np.ascontiguousarray(img)
    cv2.putText(img, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def run(real: str | None = None, out: str | None = "sim_check.png", ball_radius_mm: float = BALL_RADIUS_MM,
        every: int = 1) -> dict[str, Any]:
    """Compute every metric; write the side-by-side picture to ``out`` (if given)."""
    bm, ball_rows = ball_metrics(ball_radius_mm, every=every)
    sm, bg_rows = sensor_metrics(find_real_dir(real))
    cm, obj_rows = cost_metrics()
    metrics = {**bm, **sm, **cm}
    if out:
        w = 960
        tiles = [_label(r, "real | sim | 4x |error|") for r in ball_rows]
        tiles += [_label(np.concatenate([r, np.zeros_like(r[:, :320])], 1), "real bg | sim bg") for r in bg_rows]
        tiles += [_label(np.concatenate([r, np.zeros_like(r[:, :320])], 1), "sim demo | sim shifted") for r in obj_rows]
        tiles = [t if t.shape[1] == w else cv2.resize(t, (w, int(t.shape[0] * w / t.shape[1]))) for t in tiles]
        if not cv2.imwrite(str(out), np.concatenate(tiles, 0)[..., ::-1]):
            raise InputError(f"could not write the picture {str(out)!r}; give a writable .png path with --out")
    return metrics


def check_bounds(metrics: dict[str, Any]) -> list[str]:
    """Names of metrics outside :data:`BOUNDS`, with their values."""
    bad = []
    for k, (lo, hi) in BOUNDS.items():
        v = metrics.get(k)
        if v is None or not lo <= v <= hi:
            bad.append(f"{k}={v} not in [{lo}, {hi}]")
    return bad


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3f}"
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:.1f}" for x in v) + ")"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    """``tkc sim-check [--real DIR] [--out PNG] [--json FILE] [--ball-radius-mm R] [--every N]``; exit 1 if a bound fails."""
    ap = ArgumentParser(prog="tkc sim-check", description=__doc__.split("\n")[0])
    ap.add_argument("--real", default=None, help="folder of real GelSight Mini images (default: shared/data/gelsight_mini)")
    ap.add_argument("--out", default="sim_check.png", help="side-by-side picture (PNG)")
    ap.add_argument("--json", default=None, help="write the metrics here")
    ap.add_argument("--ball-radius-mm", type=positive_float, default=BALL_RADIUS_MM)
    ap.add_argument("--every", type=positive_int, default=1, help="use every N-th of the 24 ball presses (faster)")
    args = ap.parse_args(argv)
    if args.real and not Path(args.real).is_dir():
        raise InputError(f"--real {args.real!r} is not a folder; give the folder of real GelSight Mini images "
                         f"(or leave --real out to use shared/data/gelsight_mini)")
    for opt in ("out", "json"):
        if getattr(args, opt):
            check_output_file(getattr(args, opt), f"--{opt} file")
    metrics = run(args.real, args.out, args.ball_radius_mm, args.every)
    for k, v in metrics.items():
        bound = BOUNDS.get(k)
        print(f"{k:40s} {_fmt(v)}" + (f"   bound [{bound[0]}, {bound[1]}]" if bound else ""))
    if args.json:
        Path(args.json).write_text(json.dumps(metrics, indent=1, default=float))
    bad = check_bounds(metrics)
    for b in bad:
        print(f"OUT OF BOUNDS: {b}", file=sys.stderr)
    print(f"picture: {args.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
