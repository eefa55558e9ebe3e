"""Subcommands registered under ``tkc.command``: ``tkc eval``, ``tkc report``, ``tkc match``,
``tkc dataset``. Each is ``main(argv) -> int``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tkc.app import build_context, compose, settings_of
from tkc.cli import hydra_app, job_info, start_job
from tkc.cliargs import ArgumentParser, nonneg_float, nonneg_int, positive_float, positive_int, seed_int
from tkc.demo import Demonstration, read_image, write_image
from tkc.errors import ConfigError, FolderTaken, InputError, Interrupted, TkcError
from tkc.eval.bag_dataset import bag_dataset
from tkc.eval.dataset import read_dataset
from tkc.eval.evaluate import evaluate
from tkc.eval.generate import generate
from tkc.eval.table import killed_runs, skipped_jobs, unfinished_eval_job, write_tables
from tkc.fsutil import (atomic_write_text, check_output_dir, check_output_file, disk_full, disk_full_error, folder_lock,
                         json_text)
from tkc.geometry import SensorCalibration
from tkc.pipeline import build_pipeline
from tkc.records import failure
from tkc.report_html import REPORT, write_report
from tkc.viz import heatmap_figure, match_figure


# ---- tkc eval ------------------------------------------------------------------------------------

def eval_task(cfg: Any) -> dict[str, Any]:
    """One ``tkc eval`` job in Hydra's output dir, holding its lock (one writer per folder)."""
    out = job_info()["output_dir"]
    with folder_lock(out, "eval job folder", "give a new hydra.run.dir"):  # before anything is written
        if unfinished_eval_job(out):  # a killed job's folder is kept as it was (tkc report shows it killed)
            raise FolderTaken(f"the eval job folder {out!r} holds an eval job that was killed (a config.yaml, no "
                              f"summary.json); it is kept as it is: give a new hydra.run.dir or remove that folder first")
        return _eval_locked(cfg)


def _eval_locked(cfg: Any) -> dict[str, Any]:
    info, out, settings = start_job(cfg)
    ch = info["choices"]
    label = f"{ch.get('descriptor')}/{ch.get('correspondence')}/{ch.get('solver')}"
    try:
        if not settings.dataset:
            raise ConfigError("no dataset given; pass dataset=PATH (make one with 'tkc dataset OUT --task gear')")
        ds = read_dataset(settings.dataset)
        task_name = settings.task.name
        if ds.task and task_name and ds.task != task_name:
            print(f"tkc eval: warning: the dataset's task is {ds.task!r} but task={task_name!r} is configured; its "
                  f"pipeline hints apply (pass task={ds.task} if that config exists)", file=sys.stderr)
        if ds.partial and len(ds):  # fewer trials than planned: said, and in summary.json ("dataset_partial"); none: the error says it
            print(f"tkc eval: warning: the dataset {str(ds.root)!r} is partial: {ds.partial}; the metrics are of its "
                  f"{len(ds)} trial(s)", file=sys.stderr)
        s = evaluate(settings, ds, out, extra=info)
    except TkcError as e:
        atomic_write_text(out / "summary.json", json_text(failure(e, eval_job=True, **info).to_json(), indent=2))
        raise
    print(f"tkc eval: {s['dataset_task']} {label} on {s['n']} trials: d_error = {s['d_error_mm']:.3f} +- "
          f"{s['d_error_std_mm']:.3f} mm (median {s['median_mm']:.3f}, p95 {s['p95_mm']:.3f}, max {s['max_mm']:.3f}), "
          f"angle {s['angle_error_deg']:.2f} deg, gross (> {s['gross_mm']:g} mm) {100 * s['gross_failure_rate']:.1f}% "
          f"[cache {s['cache']}] -> {out}")
    return s


def eval_main(argv: Sequence[str]) -> int:
    """``tkc eval [OVERRIDES...] [-m]``."""
    return hydra_app("eval", eval_task, list(argv), prog="tkc eval")


# ---- tkc report ----------------------------------------------------------------------------------

def report_main(argv: Sequence[str]) -> int:
    """``tkc report DIR... [--out DIR] [--gross-mm X]``: rebuild or merge sweep tables."""
    p = ArgumentParser(prog="tkc report", description="Rebuild the table of one sweep folder, or merge "
                                "several: a row per configuration, the chosen options and the metrics.")
    p.add_argument("dirs", nargs="+", help="sweep folders (or job folders) holding */summary.json")
    p.add_argument("--out", help="where to write table.csv/table.md/errors.png (default: the only DIR, or ./report)")
    p.add_argument("--gross-mm", type=positive_float, default=None,
                   help="re-score eval jobs from their predictions.csv with this gross-failure threshold")
    p.add_argument("--no-plots", action="store_true", help="skip errors.png")
    p.add_argument("--html", action="store_true", help="write one self-contained report.html (images inlined, opens "
                   "offline) for each DIR instead: a run folder, an eval job or a sweep folder")
    a = p.parse_args(list(argv))
    for d in a.dirs:
        if not Path(d).is_dir():
            raise InputError(f"{d!r} is not a folder; give sweep folders such as multirun/2026-01-01/12-00-00")
    if a.html:
        for d in a.dirs:
            target = Path(a.out) / REPORT if a.out and len(a.dirs) == 1 else Path(d) / REPORT
            try:
                print(f"report: {write_report(d, target)}")
            except OSError as e:
                if not disk_full(e):
                    raise
                raise disk_full_error(target.parent, f"no {REPORT} written", "give another --out") from None
        return 0
    out = Path(a.out) if a.out else (Path(a.dirs[0]) if len(a.dirs) == 1 else Path("report"))
    check_output_dir(out, "report folder")  # before any job is read
    for job, why in skipped_jobs(a.dirs):  # every job left out, and why
        print(f"tkc report: warning: left out {job!r}: {why}", file=sys.stderr)
    for run, n in killed_runs(a.dirs):  # records but no summary.json: reported, never rewritten
        what = f"has {n} record(s) but no summary.json (its run" if n is not None else \
            "is a tkc eval job without a summary.json (its process"
        print(f"tkc report: warning: {run!r} {what} was killed); it is reported as killed", file=sys.stderr)
    try:
        res = write_tables(a.dirs, out, gross_mm=a.gross_mm, plots=not a.no_plots)
    except OSError as e:
        if not disk_full(e):
            raise
        raise disk_full_error(out, "the tables are whole or absent", "give another --out") from None
    if not res["jobs"]:
        raise InputError(f"no job folders with summary.json below {', '.join(a.dirs)}; run a sweep first (tkc run -m / tkc eval -m)")
    print(res["markdown"], end="")
    for kind, (csv_p, md_p, table) in res["tables"].items():
        print(f"report: {md_p} and {csv_p} ({len(table)} configurations from {res['jobs']} jobs)")
    return 0


# ---- tkc match -----------------------------------------------------------------------------------

_NEGATIVE_KP = __import__("re").compile(r"^-[\d.]+,[-+]?[\d.]+$")
_KEYPOINT = __import__("re").compile(r"^[-+]?[\d.]+,[-+]?[\d.]+$")


def _keypoint(s: str) -> list[float]:
    try:
        u, v = (float(x) for x in s.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"keypoint {s!r} must be u,v in pixels, e.g. 79,61") from None
    return [u, v]


def match_main(argv: Sequence[str]) -> int:
    """``tkc match GOAL.png CURRENT.png --keypoints u,v u,v [OVERRIDES...]``."""
    p = ArgumentParser(
        prog="tkc match", description="Find goal keypoints in a current image, print dP and write the figure. "
        "Extra arguments are config overrides, e.g. descriptor=ncc solver=two_point sensor=gelsight_mini.")
    p.add_argument("goal")
    p.add_argument("current")
    p.add_argument("--keypoints", "-k", nargs="+", required=True, metavar="U,V",
                   help="goal keypoints in pixels of GOAL")
    p.add_argument("--descriptor"), p.add_argument("--correspondence"), p.add_argument("--solver")
    p.add_argument("--out", default="match.png", help="figure path (heatmaps go to <stem>_heatmaps.png)")
    p.add_argument("--json", action="store_true", help="print the estimate as JSON")
    # a negative keypoint (-5,61) would read as an option: a leading space keeps it a value
    argv = [f" {t}" if _NEGATIVE_KP.match(t) else t for t in argv]
    a, overrides = p.parse_known_args(list(argv))
    bad = [o for o in overrides if o.startswith("-")]
    if bad:
        raise ConfigError(f"unknown option(s) {bad}; see 'tkc match --help'")
    out = check_output_file(a.out, "--out figure")
    if out.suffix.lower() not in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        raise InputError(f"--out {a.out!r} has no image extension; give a .png (or .jpg) file name")
    # keypoints that argparse left among the overrides (--keypoints=U,V U,V ...) are keypoints
    a.keypoints += [o for o in overrides if _KEYPOINT.match(o.strip())]
    overrides = [o for o in overrides if not _KEYPOINT.match(o.strip())]
    overrides += [k for k in a.keypoints if "=" in k]  # overrides written right after the keypoints
    try:
        keypoints = [_keypoint(k) for k in a.keypoints if "=" not in k]
    except argparse.ArgumentTypeError as e:
        raise InputError(str(e)) from None
    for g in ("descriptor", "correspondence", "solver"):
        if getattr(a, g):
            overrides.append(f"{g}={getattr(a, g)}")
    # the keypoints given are the ones matched: no task-proposed extras unless asked for after this
    settings = settings_of(compose("config", ["++task.pipeline.extra_keypoints=0", *overrides]))  # checked once
    goal, cur = read_image(a.goal), read_image(a.current)
    calib = settings.calibration
    if tuple(calib.image_size) != goal.shape[:2]:
        calib = SensorCalibration.from_config({**calib.as_dict(), "image_size": list(goal.shape[:2])})
    demo = Demonstration(image=goal, keypoints_uv=np.asarray(keypoints), gripper_width_mm=0.0, calibration=calib)
    pipe = build_pipeline(settings, build_context(settings, calibration=calib))
    pipe.set_goal(demo)
    est = pipe.estimate(cur)
    write_image(out, match_figure(goal, cur, est.matches))
    hm = heatmap_figure(cur, est.matches)
    hm_path = out.with_name(out.stem + "_heatmaps" + out.suffix)
    if hm is not None:
        write_image(hm_path, hm)
    d = est.displacement
    if a.json:  # only JSON on stdout
        print(json_text({**est.record(), "figure": str(out), **({"heatmaps": str(hm_path)} if hm is not None else {})},
                        indent=2))
        return 0
    else:
        for i, (g, c, s) in enumerate(zip(est.matches.goal_uv, est.matches.current_uv, est.matches.scores)):
            print(f"keypoint {i}: goal ({g[0]:.1f}, {g[1]:.1f}) -> current ({c[0]:.1f}, {c[1]:.1f}) px, score {s:.3f}")
        print(f"dP = ({d.x_mm:+.3f} mm, {d.z_mm:+.3f} mm, {d.theta_deg:+.2f} deg), |dP| = {d.norm_mm:.3f} mm, "
              f"residual {est.residual_mm:.3f} mm{'' if est.kind != 'refused' else ' (not confident: ' + est.reason + ')'}")
    print(f"figure: {out}" + (f", heatmaps: {hm_path}" if hm is not None else ""))
    return 0


# ---- tkc dataset ---------------------------------------------------------------------------------

def dataset_main(argv: Sequence[str]) -> int:
    """``tkc dataset OUT [--task gear] [--trials 200] [--seed 0] [--range-mm 5] [--theta-deg 0] [OVERRIDES...]``,
    or ``tkc dataset OUT --bag BAG --offsets CSV --demo DEMO [--topic T]`` (a ROS 2 bag, docs/ros.md)."""
    p = ArgumentParser(
        prog="tkc dataset", description="Generate an evaluation dataset in the simulator with the paper's protocol: "
        "offsets uniform in +-RANGE mm in x and z (and +-THETA deg), one tactile image per trial. Extra "
        "arguments are config overrides (sensor.noise_std=2 ...).")
    p.add_argument("out", help="new dataset folder")
    p.add_argument("--task", default="gear")
    p.add_argument("--trials", "-n", type=positive_int, default=200)
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--range-mm", type=nonneg_float, default=5.0)
    p.add_argument("--theta-deg", type=nonneg_float, default=0.0)
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--progress", default="auto", choices=["auto", "true", "false"])
    p.add_argument("--bag", help="instead of the simulator: the images of a ROS 2 bag (pip install '.[ros]')")
    p.add_argument("--topic", help="the bag's image topic (default: its only one)")
    p.add_argument("--offsets", help="with --bag: CSV of each image's true dP, columns [index,]x_mm,z_mm,theta_deg")
    p.add_argument("--demo", help="with --bag: the demonstration folder the offsets are measured from")
    a, overrides = p.parse_known_args(list(argv))
    bad = [o for o in overrides if o.startswith("-")]
    if bad:
        raise ConfigError(f"unknown option(s) {bad}; see 'tkc dataset --help'")
    if a.bag or a.offsets or a.topic:
        return _bag_dataset(a, overrides)
    cfg = compose("config", [f"task={a.task}", f"seed={a.seed}", *overrides])
    check_output_dir(a.out, "dataset folder")  # before the simulator starts
    try:
        generate(cfg, a.out, a.trials, a.range_mm, a.theta_deg, overwrite=a.overwrite, progress=a.progress)
    except KeyboardInterrupt as e:  # the writer flushes each trial: what was recorded is a valid dataset
        try:
            n = len(read_dataset(a.out))
        except TkcError:
            n = 0
        raise Interrupted.of(e, f" after {n} trial(s); {str(a.out)!r} is a valid dataset of those "
                                f"(rerun with --overwrite for all {a.trials})") from None
    except OSError as e:
        if not disk_full(e):
            raise
        raise disk_full_error(a.out, f"{_trials_kept(a.out)} trial(s) kept, a valid dataset of those",
                              "give another dataset folder") from None
    return 0


def _trials_kept(out: Any) -> int:
    try:
        return len(read_dataset(out))
    except TkcError:
        return 0


def _bag_dataset(a: argparse.Namespace, overrides: list[str]) -> int:
    """``tkc dataset OUT --bag BAG --offsets CSV --demo DEMO``: the dataset of a recorded bag."""
    if not (a.bag and a.offsets and a.demo) or overrides:
        raise ConfigError("a dataset from a bag needs --bag BAG --offsets CSV --demo DEMO (and optionally --topic T), "
                          "and no simulator options" + (f"; got {' '.join(overrides)}" if overrides else ""))

    check_output_dir(a.out, "dataset folder")
    n = bag_dataset(a.out, a.bag, a.offsets, a.demo, topic=a.topic, overwrite=a.overwrite)
    print(f"tkc dataset: {n} trials from {a.bag} -> {a.out} (evaluate: tkc eval dataset={a.out})")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(eval_main(sys.argv[1:]))
