"""Pictures of correspondences and sweeps.

* :func:`match_figure` (OpenCV, cheap enough for every loop iteration): goal and current image
  side by side, each goal keypoint joined to its match by a line coloured by score (the paper's
  Figs. 6-7).
* :func:`heatmap_figure` (OpenCV): per keypoint, its similarity map over the current image.
* :func:`error_distribution_plot` (matplotlib, Agg): error distribution per configuration of a sweep.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import cv2
import numpy as np

from tkc.types import Image, Matches

FONT = cv2.FONT_HERSHEY_SIMPLEX


def score_colour(score: float) -> tuple[int, int, int]:
    """RGB from red (score <= 0.5) through yellow (0.75) to green (score 1)."""
    s = float(np.clip((score - 0.5) / 0.5, 0.0, 1.0)) if np.isfinite(score) else 0.0
    return (255, int(round(255 * 2 * s)), 0) if s < 0.5 else (int(round(255 * 2 * (1 - s))), 255, 0)


def _colour_bar(width: int, height: int = 14) -> Image:
    """A horizontal legend of :func:`score_colour` from 0.5 (left) to 1.0 (right), RGB."""
    bar = np.zeros((height, width, 3), np.uint8)
    for x in range(width):
        bar[:, x] = score_colour(0.5 + 0.5 * x / max(1, width - 1))
    return bar


def _dashed(img: np.ndarray, p: tuple[int, int], q: tuple[int, int], col: tuple[int, int, int], dash: int = 8) -> None:
    """A dashed line from p to q (pixels)."""
    n = max(1, int(np.hypot(q[0] - p[0], q[1] - p[1]) // dash))
    pts = np.linspace(p, q, n + 1).round().astype(int)
    for a, b in zip(pts[0::2], pts[1::2]):
        cv2.line(img, tuple(int(x) for x in a), tuple(int(x) for x in b), col, 1, cv2.LINE_AA)


def match_figure(goal: Image, current: Image, matches: Matches, scale: int = 2,
                 truth_uv: np.ndarray | None = None) -> Image:
    """Goal (left) and current (right) side by side, each goal keypoint joined to its match.

    Args:
        goal, current: uint8 ``[H, W, 3]`` RGB.
        matches: the correspondences (pixels of the unscaled images).
        scale: integer magnification.
        truth_uv: optional ``[K, 2]`` true locations in the current image, drawn as white crosses.
    Returns:
        RGB uint8 ``[scale*H + 22, scale*2W, 3]``: the pair, then a score legend (0.5 red .. 1 green).
    """
    h, w = goal.shape[:2]
    canvas = np.concatenate([np.asarray(goal), np.asarray(current)], axis=1)
    canvas = np.ascontiguousarray(cv2.resize(canvas, (2 * w * scale, h * scale), interpolation=cv2.INTER_NEAREST))

    def px(uv: np.ndarray, dx: float = 0.0) -> tuple[int, int]:
        return int(round((uv[0] + 0.5 + dx) * scale)), int(round((uv[1] + 0.5) * scale))

    if truth_uv is not None:
        for t in np.asarray(truth_uv).reshape(-1, 2):
            cv2.drawMarker(canvas, px(t, w), (255, 255, 255), cv2.MARKER_CROSS, 12, 1, cv2.LINE_AA)
    valid = matches.valid_mask
    for i, (g, c, s) in enumerate(zip(matches.goal_uv, matches.current_uv, matches.scores)):
        col = score_colour(float(s)) if valid[i] else (150, 150, 150)  # rejected by the correspondence: grey
        p, q = px(g), px(c, w)
        cv2.circle(canvas, p, 5, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.circle(canvas, q, 5, col, 2, cv2.LINE_AA)
        if valid[i]:
            cv2.line(canvas, p, q, col, 1, cv2.LINE_AA)
        else:
            cv2.drawMarker(canvas, q, col, cv2.MARKER_TILTED_CROSS, 12, 2, cv2.LINE_AA)
            _dashed(canvas, p, q, col)
        label = f"{i}:{s:.2f}" + ("" if valid[i] else " rejected")
        cv2.putText(canvas, label, (q[0] + 6, q[1] - 6), FONT, 0.45, col, 1, cv2.LINE_AA)
    cv2.putText(canvas, "goal", (6, 16), FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(canvas, "current", (w * scale + 6, 16), FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    legend = np.zeros((22, canvas.shape[1], 3), np.uint8)
    bw = min(200, canvas.shape[1] // 3)
    legend[4:18, 60:60 + bw] = _colour_bar(bw)
    cv2.putText(legend, "0.5", (30, 16), FONT, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(legend, "1.0 score", (66 + bw, 16), FONT, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return np.concatenate([canvas, legend], axis=0)


def heatmap_figure(current: Image, matches: Matches, scale: int = 1, alpha: float = 0.55) -> Image | None:
    """Each keypoint's similarity map over the current image, one panel per keypoint, in a row.

    The ``[K, h, w]`` maps on the descriptor grid are stretched to the image, mapped with the
    'jet' colour map from their own minimum (blue) to maximum (red) and blended over the image;
    the match is a white circle. Returns RGB uint8 ``[scale*H, K*scale*W, 3]``, or None when
    the correspondence gave no heatmaps (e.g. image registration).
    """
    if matches.heatmaps is None or len(matches.heatmaps) == 0:
        return None
    cur = np.asarray(current)
    h, w = cur.shape[:2]
    panels = []
    for i, hm in enumerate(np.asarray(matches.heatmaps, dtype=np.float32)):
        finite = np.isfinite(hm)  # a descriptor's NaN (refused as an estimate) is drawn as the lowest score
        lo, hi = (float(hm[finite].min()), float(hm[finite].max())) if finite.any() else (0.0, 0.0)
        norm = np.zeros_like(hm) if hi <= lo else np.where(finite, (np.where(finite, hm, lo) - lo) / (hi - lo), 0.0)
        norm = norm.astype(np.float32)
        big = cv2.resize(norm, (w, h), interpolation=cv2.INTER_LINEAR)
        col = cv2.cvtColor(cv2.applyColorMap((big * 255).astype(np.uint8), cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
        panel = (alpha * col + (1 - alpha) * cur).clip(0, 255).astype(np.uint8)
        if scale != 1:
            panel = cv2.resize(panel, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
        panel = np.ascontiguousarray(panel)
        c = matches.current_uv[i]
        q = (int(round((c[0] + 0.5) * scale)), int(round((c[1] + 0.5) * scale)))
        cv2.circle(panel, q, 6, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(panel, f"kp {i}  max {hi:.2f}", (6, 16), FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        panels.append(panel)
    return np.concatenate(panels, axis=1)


def error_distribution_plot(errors: Mapping[str, Sequence[float]], path: str | Path, xlabel: str = "error (mm)",
                            title: str = "", threshold: float | None = None) -> Path:
    """A horizontal box plot (with the points) of errors per configuration, written as PNG.

    Args:
        errors: label -> per-trial (or per-seed) errors.
        path: output PNG.
        threshold: draw a dashed vertical line there (the gross-failure threshold).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    labels = list(errors)
    data = [np.asarray(errors[k], dtype=np.float64) for k in labels]
    data = [d[np.isfinite(d)] for d in data]
    fig, ax = plt.subplots(figsize=(8, 0.5 * len(labels) + 1.6))
    try:
        boxes = [d if d.size else [np.nan] for d in data]
        try:
            ax.boxplot(boxes, orientation="horizontal", showfliers=False)  # matplotlib >= 3.10
        except TypeError:
            ax.boxplot(boxes, vert=False, showfliers=False)
        rng = np.random.default_rng(0)
        for i, d in enumerate(data, start=1):
            ax.scatter(d, i + rng.uniform(-0.15, 0.15, d.size), s=6, alpha=0.4, color="tab:blue")
        ax.set_yticks(range(1, len(labels) + 1), labels, fontsize=8)
        ax.invert_yaxis()  # the first configuration on top, as in the table
        if threshold is not None:
            ax.axvline(threshold, ls="--", color="tab:red", lw=1)
        ax.set_xlabel(xlabel)
        if title:
            ax.set_title(title)
        ax.grid(axis="x", alpha=0.3)
        import warnings

        with warnings.catch_warnings():  # labels too long to fit: the figure keeps its layout, no warning line
            warnings.filterwarnings("ignore", message="Tight layout not applied", category=UserWarning)
            fig.tight_layout()
        path = Path(path)
        from tkc.fsutil import atomic_path

        with atomic_path(path) as tmp:  # whole or absent (a full disk)
            fig.savefig(tmp, dpi=100, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
