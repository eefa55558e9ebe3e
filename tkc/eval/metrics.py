"""Accuracy metrics: the paper's eq. (1) and the statistics an ablation needs.

eq. (1): ``d_error = 1/N * sum_i sqrt((x_real_i - x_est_i)^2 + (z_real_i - z_est_i)^2)`` (mm),
reported with its (population) standard deviation, as the paper's "1.29 mm, std 0.71 mm".
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from tkc.geometry import wrap_deg  # the one owner of angle wrapping; re-exported

GROSS_MM = 2.0  # default gross-failure threshold, mm


def trial_errors(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-trial errors of estimated vs true dP.

    Args:
        pred, truth: ``[N, 3]`` (x_mm, z_mm, theta_deg).
    Returns:
        ``(err_mm [N], err_deg [N])``: Euclidean x-z error (the summand of eq. (1)) and the
        absolute wrapped angle error.
    """
    p = np.asarray(pred, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(truth, dtype=np.float64).reshape(-1, 3)
    if p.shape != t.shape:
        raise ValueError(f"pred {p.shape} and truth {t.shape} differ")
    err_mm = np.hypot(p[:, 0] - t[:, 0], p[:, 1] - t[:, 1])
    err_deg = np.abs(wrap_deg(p[:, 2] - t[:, 2]))
    return err_mm, err_deg


def d_error(pred: np.ndarray, truth: np.ndarray) -> float:
    """The paper's eq. (1), mm."""
    return float(trial_errors(pred, truth)[0].mean())


def summarize(err_mm: Sequence[float], err_deg: Sequence[float] | None = None,
              gross_mm: float = GROSS_MM) -> dict[str, float]:
    """Statistics of per-trial errors.

    Returns a flat dict: ``n``, ``d_error_mm`` (eq. (1)), ``d_error_std_mm`` (population std),
    ``median_mm``, ``p95_mm``, ``max_mm``, ``angle_error_deg`` (mean), ``angle_error_std_deg``,
    ``angle_max_deg``, ``gross_failure_rate`` (fraction with error > ``gross_mm``) and ``gross_mm``.
    Empty input gives ``n = 0`` and NaNs.
    """
    e = np.asarray(err_mm, dtype=np.float64).ravel()
    a = np.asarray(err_deg if err_deg is not None else [], dtype=np.float64).ravel()
    out: dict[str, float] = {"n": int(e.size)}
    nan = math.nan
    if e.size:
        out.update(
            d_error_mm=float(e.mean()), d_error_std_mm=float(e.std()), median_mm=float(np.median(e)),
            p95_mm=float(np.percentile(e, 95)), max_mm=float(e.max()),
            gross_failure_rate=float((e > gross_mm).mean()),
        )
    else:
        out.update(d_error_mm=nan, d_error_std_mm=nan, median_mm=nan, p95_mm=nan, max_mm=nan,
                   gross_failure_rate=nan)
    if a.size:
        out.update(angle_error_deg=float(a.mean()), angle_error_std_deg=float(a.std()), angle_max_deg=float(a.max()))
    else:
        out.update(angle_error_deg=nan, angle_error_std_deg=nan, angle_max_deg=nan)
    out["gross_mm"] = float(gross_mm)
    return out


# ---- closed loop (tkc run) -------------------------------------------------------------------

#: per-run metrics of a closed-loop summary.json that are averaged over seeds.
LOOP_METRICS = ("success", "converged", "iterations", "final_error_mm", "final_error_deg", "initial_error_mm", "wall_s")


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)):
        return float(v)
    if isinstance(v, str) and v.strip().lower() in ("true", "false"):
        return float(v.strip().lower() == "true")
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(f) else f


def mean_std(values: Iterable[Any]) -> tuple[float, float, int]:
    """Mean, population std and count of the numeric values (non-numbers ignored)."""
    xs = np.array([x for x in (_num(v) for v in values) if x is not None], dtype=np.float64)
    if not xs.size:
        return math.nan, math.nan, 0
    return float(xs.mean()), float(xs.std()), int(xs.size)


def aggregate(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str]) -> dict[str, float]:
    """``<metric>_mean`` / ``<metric>_std`` over rows (e.g. seeds) for each metric, plus ``n``."""
    out: dict[str, float] = {"n": len(rows)}
    for m in metrics:
        mu, sd, k = mean_std(r.get(m) for r in rows)
        if k:
            out[f"{m}_mean"], out[f"{m}_std"] = mu, sd
    return out
