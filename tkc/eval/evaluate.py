"""``tkc eval``: offline accuracy of one pipeline configuration on a dataset.

Two phases: (1) matching — describe every current image and find the goal keypoints in it
(the expensive part, cached per dataset x descriptor x correspondence x keypoints); (2) solving —
the configured solver turns each trial's matches into dP through :meth:`tkc.pipeline.Pipeline.estimate`
(replaying the cached matches), and the estimates are scored against the ground truth.

The job folder gets ``summary.json`` (metrics, choices), ``predictions.csv`` (one row per trial),
``figures/`` (match and heatmap pictures for a sample of trials) and ``errors.png``.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import torch

from tkc import events as tkc_events
from tkc import registry
from tkc.app import build_context
from tkc.demo import check_keypoints, write_image
from tkc.errors import ConfigError
from tkc.eval.cache import matches_key, MatchesCache, read_predictions, write_predictions
from tkc.eval.dataset import Dataset
from tkc.eval.metrics import summarize, trial_errors, wrap_deg
from tkc.fsutil import inside, make_dirs
from tkc.fsutil import atomic_write_text, check_output_dir, json_text
from tkc.interfaces import Correspondence, DescriptorModel
from tkc.pipeline import Pipeline, build_pipeline
from tkc.records import EvalSummary
from tkc.settings import Settings, settings_of
from tkc.types import DenseDescriptors, Matches, Pose2D
from tkc.viz import error_distribution_plot, heatmap_figure, match_figure

#: metric columns of an eval row, in table order.
EVAL_METRICS = ("d_error_mm", "d_error_std_mm", "median_mm", "p95_mm", "max_mm", "angle_error_deg",
                "gross_failure_rate", "n")


def progress_bar(total: int, desc: str, progress: Any = "auto"):
    """A tqdm bar on stderr; ``progress`` True/False, or "auto" = only when stderr is a terminal."""
    from tqdm import tqdm

    if isinstance(progress, str):
        show = sys.stderr.isatty() if progress == "auto" else progress.lower() in ("true", "1", "yes")
    else:
        show = bool(progress)
    return tqdm(total=total, desc=desc, disable=not show, leave=False, dynamic_ncols=True, file=sys.stderr)


def sample_indices(n: int, k: int) -> list[int]:
    """``k`` trial indices spread evenly over ``range(n)`` (first and last included)."""
    if n <= 0 or k <= 0:
        return []
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, min(k, n))})


def true_current_uv(offset: Pose2D, goal_uv: np.ndarray, calib) -> np.ndarray:
    """Where the goal keypoints truly are in a current image whose true dP is ``offset``.

    The object moves by ``offset^-1`` in the gripper frame (the same relation as
    ``Estimate.transform = Estimate.displacement^-1``).
    """
    return calib.mm_to_px(offset.inverse().apply(calib.px_to_mm(goal_uv)))


def compute_matches(pipeline: Pipeline, dataset: Dataset, goal_uv: np.ndarray, keep: Sequence[int],
                    batch_size: int = 8, progress: Any = "auto") -> dict[str, np.ndarray]:
    """Phase 1: correspondences of every trial. ``keep``: trial indices whose heatmaps are kept."""
    n, k = len(dataset), len(goal_uv)
    out: dict[str, np.ndarray] = {"current_uv": np.zeros((n, k, 2)), "scores": np.zeros((n, k)), "valid": np.ones((n, k), bool),
                                  "describe_s": np.zeros(n), "match_s": np.zeros(n)}
    keep = set(keep)
    bs = max(1, int(batch_size))
    with progress_bar(n, f"describe+match ({pipeline.descriptor.name}/{pipeline.correspondence.name})", progress) as bar:
        for start in range(0, n, bs):
            idx = list(range(start, min(n, start + bs)))
            images = [dataset.image(i) for i in idx]
            t0 = time.perf_counter()
            descs = pipeline.describe_batch(images)  # background subtraction, as estimate() does
            t_desc = (time.perf_counter() - t0) / len(idx)
            for i, d in zip(idx, descs):
                t1 = time.perf_counter()
                m = pipeline.match_described(d, goal_uv)
                out["match_s"][i] = time.perf_counter() - t1
                out["describe_s"][i] = t_desc
                out["current_uv"][i] = m.current_uv
                out["scores"][i] = m.scores
                out["valid"][i] = m.valid_mask
                if i in keep and m.heatmaps is not None:
                    out[f"heatmaps_{i}"] = np.asarray(m.heatmaps, dtype=np.float16)
            bar.update(len(idx))
    return out


def evaluate(cfg: Settings | Mapping[str, Any], dataset: Dataset, out_dir: str | Path,
             extra: Mapping[str, Any] | None = None, echo: Callable[[str], Any] = print) -> dict[str, Any]:
    """Evaluate the pipeline of the checked settings (descriptor, correspondence, solver,
    pipeline, confidence, eval) on ``dataset``; writes the job folder ``out_dir`` and returns the
    summary. A plain config is checked on entry (:func:`tkc.settings.settings_of`)."""
    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = settings_of(cfg)
    ev = s.eval
    gross, n_fig, progress = ev.gross_mm, ev.figures, ev.progress
    if len(dataset) == 0:
        raise ConfigError(f"dataset {str(dataset.root)!r} has no trials; generate or record some first")
    demo = dataset.demo
    if ev.keypoints_uv:
        demo.keypoints_uv = check_keypoints(list(ev.keypoints_uv), demo.image_size, "eval.keypoints_uv")
    context = build_context(s, out, calibration=demo.calibration)
    registry.seed_everything(context.seed)
    pipeline = build_pipeline(s, context)
    pipeline.set_goal(demo)  # describes the goal once; checks K against the solver; may add keypoints
    events = tkc_events.build_observers(s, context)  # viz: a timeline of trials (tkc.events)
    events.emit(tkc_events.Demonstration(demo))
    goal_uv = np.asarray(pipeline.keypoints_uv, dtype=np.float64)
    fig_idx = sample_indices(len(dataset), n_fig)

    if ev.cache_dir:
        check_output_dir(ev.cache_dir, "eval.cache_dir folder")  # before any trial is computed
    cache = MatchesCache(ev.cache_dir)
    prep = {"subtract_background": s.pipeline.subtract_background,  # what changes the described images
            "background_gain": s.pipeline.background_gain}
    key = matches_key(dataset.fingerprint(), {**s.plugin("descriptor").as_config(), "_preprocess": prep},
                      s.plugin("correspondence").as_config(), goal_uv)
    arrays = cache.load(key)
    cache_state = "hit"
    if arrays is None or arrays["current_uv"].shape[:2] != (len(dataset), len(goal_uv)):
        cache_state = "miss" if cache.root else "off"
        arrays = compute_matches(pipeline, dataset, goal_uv, fig_idx, ev.batch_size, progress)
        try:
            cache.save(key, arrays)
        except OSError as e:  # the results are kept; only the next run recomputes them
            cache_state = "write failed"
            print(f"tkc eval: warning: could not write the matches cache in {str(cache.root)!r} ({e.strerror or e}); "
                  f"the results are kept, the next run recomputes the matches", file=sys.stderr)
    # phase 2: the same pipeline stages (solve, contact registration, refine, verify) with the
    # cached matches as an input
    truth = dataset.truth()
    preds = np.zeros((len(dataset), 3))
    rows: list[dict[str, Any]] = []
    estimates = []
    for i, t in enumerate(dataset.trials):
        cached = Matches(goal_uv, arrays["current_uv"][i], arrays["scores"][i], arrays.get(f"heatmaps_{i}"),
                         valid=arrays["valid"][i] if "valid" in arrays else None)
        est = pipeline.estimate(dataset.image(i), matches=cached)
        d = est.displacement
        preds[i] = (d.x_mm, d.z_mm, d.theta_deg)
        estimates.append(est)
        rows.append({"trial": t.trial, "image": t.image, "true_x_mm": t.x_mm, "true_z_mm": t.z_mm,
                     "true_theta_deg": t.theta_deg, "x_mm": round(d.x_mm, 5), "z_mm": round(d.z_mm, 5),
                     "theta_deg": round(d.theta_deg, 5), "residual_mm": round(est.residual_mm, 5) if math.isfinite(est.residual_mm) else "",
                     "used": int(np.sum(est.used)) if est.used is not None else len(goal_uv),
                     "confident": est.kind != "refused", "kind": est.kind,
                     "inliers": int(np.sum(est.inliers)) if est.inliers is not None else "",
                     "min_score": round(float(np.min(est.matches.scores)), 5),
                     "scores": json.dumps(np.round(est.matches.scores, 4).tolist()),
                     "current_uv": json.dumps(np.round(est.matches.current_uv, 3).tolist())})
    err_mm, err_deg = trial_errors(preds, truth)
    h, w = demo.image_size
    visible = np.array([_in_view(true_current_uv(t.offset, goal_uv, demo.calibration), h, w) for t in dataset.trials])
    for r, e, a, vis in zip(rows, err_mm, err_deg, visible):
        r["error_mm"], r["error_deg"], r["visible"] = round(float(e), 5), round(float(a), 5), bool(vis)
    write_predictions(out / "predictions.csv", rows)
    if events.active:  # the trials' images are read again only when an observer watches
        for i, t in enumerate(dataset.trials):
            events.emit(tkc_events.Trial(i, t.trial, dataset.image(i), estimates[i], demo.image, t.offset,
                                         float(err_mm[i]), float(err_deg[i])))
    metrics = summarize(err_mm, err_deg, gross)

    figures = []
    worst = [int(j) for j in np.argsort(-np.nan_to_num(err_mm, nan=np.inf))[:n_fig]]  # drawn too: report.html shows them first
    for i in sorted(set(fig_idx) | set(worst)):
        img = dataset.image(i)
        est = estimates[i]
        tuv = true_current_uv(dataset.trials[i].offset, goal_uv, demo.calibration)

        rel = f"figures/trial_{dataset.trials[i].trial:06d}_matches.png"
        make_dirs(out, "figures")  # never through a symlinked figures/
        write_image(inside(out, rel), match_figure(demo.image, img, est.matches, truth_uv=tuv))
        figures.append(rel)
        hm = heatmap_figure(img, est.matches)
        if hm is not None:
            rel = f"figures/trial_{dataset.trials[i].trial:06d}_heatmaps.png"
            write_image(inside(out, rel), hm)
            figures.append(rel)

    label = "/".join(s.plugin(g).name for g in ("descriptor", "correspondence", "solver"))
    error_distribution_plot({label: err_mm}, out / "errors.png", title=f"{dataset.task}: eq. (1) per trial", threshold=gross)

    extra = dict(extra or {})
    choices = dict(extra.pop("choices", {}) or {})
    if dataset.task:
        choices["task"] = dataset.task
    summary: dict[str, Any] = {
        "kind": "eval", "status": "ok", "choices": choices, **extra,
        "dataset": str(dataset.root), "dataset_task": dataset.task, "dataset_source": dataset.meta.get("source", ""),
        "renderer": dataset.meta.get("renderer", ""),
        **({"dataset_partial": dataset.partial, "dataset_trials_planned": dataset.planned} if dataset.partial else {}),
        **{k: (round(v, 5) if isinstance(v, float) and math.isfinite(v) else v) for k, v in metrics.items()},
        "mean_abs_x_mm": round(float(np.abs(preds[:, 0] - truth[:, 0]).mean()), 5),
        "mean_abs_z_mm": round(float(np.abs(preds[:, 1] - truth[:, 1]).mean()), 5),
        "confident_rate": round(float(np.mean([e.kind != "refused" for e in estimates])), 5),
        **visible_metrics(err_mm, visible),
        "describe_ms": round(1000 * float(np.mean(arrays["describe_s"])), 3),
        "match_ms": round(1000 * float(np.mean(arrays["match_s"])), 3),
        "cache": cache_state, "figures": figures, "wall_s": round(time.perf_counter() - t_start, 3),
    }
    summary = EvalSummary.from_json(summary).to_json()  # checked as every reader reads it; format, version
    atomic_write_text(out / "summary.json", json_text(summary, indent=2))
    events.summary = EvalSummary.from_json(summary)
    events.close()
    return summary


def _in_view(uv: np.ndarray, h: int, w: int) -> bool:
    return bool(((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)).all())


def visible_metrics(err_mm: np.ndarray, visible: np.ndarray) -> dict[str, float]:
    """``visible_rate``: fraction of trials whose keypoints all truly lie inside the current image;
    ``d_error_visible_mm``: eq. (1) over those trials only (NaN if none)."""
    e, v = np.asarray(err_mm, dtype=np.float64), np.asarray(visible, dtype=bool)
    return {"visible_rate": round(float(v.mean()), 5) if v.size else math.nan,
            "d_error_visible_mm": round(float(e[v].mean()), 5) if v.any() else math.nan}


def rescore(job_dir: str | Path, gross_mm: float) -> dict[str, Any]:
    """Recompute a job's metrics from its predictions.csv (no model), with another threshold;
    returns the updated summary (summary.json is rewritten)."""
    job = Path(job_dir)
    s = EvalSummary.from_json(json.loads((job / "summary.json").read_text())).to_json()
    rows = read_predictions(job / "predictions.csv")
    pred = np.array([[r["x_mm"], r["z_mm"], r["theta_deg"]] for r in rows]).reshape(-1, 3)
    truth = np.array([[r["true_x_mm"], r["true_z_mm"], r["true_theta_deg"]] for r in rows]).reshape(-1, 3)
    e, a = trial_errors(pred, truth)
    m = summarize(e, a, gross_mm)
    if rows and "visible" in rows[0]:
        m.update(visible_metrics(e, np.array([r["visible"] for r in rows], dtype=bool)))
    s.update({k: (round(v, 5) if isinstance(v, float) and math.isfinite(v) else v) for k, v in m.items()})
    atomic_write_text(job / "summary.json", json_text(s, indent=2))
    return s


__all__ = ["EVAL_METRICS", "evaluate", "rescore", "compute_matches", "sample_indices", "true_current_uv", "wrap_deg"]
