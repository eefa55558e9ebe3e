"""The plots of ``report.html`` as inline SVG, drawn by matplotlib (its SVG backend, text kept as
``<text>`` so the labels are searchable and no font is embedded).

Every mark of a value is a marker inside a group whose id starts with ``values`` (one ``<use>``
per value), so a test or a reader can count them; matplotlib escapes every label.
"""
from __future__ import annotations

import io
import math
import re
from typing import Mapping, Sequence

import numpy as np

PALETTE = ("#2f6fdb", "#c23b2f", "#1f8f4e", "#c98a07", "#7d3fc2", "#0f8a99", "#6b7684")
NOTHING = '<p class="muted">(nothing to plot)</p>'
NO_ERRORS = '<p class="muted">(no errors to plot)</p>'


def _svg(fig) -> str:
    """The figure as an inline ``<svg>`` element: no XML prologue, no metadata (nothing links out)."""
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    with plt.rc_context({"svg.fonttype": "none", "svg.hashsalt": "tkc"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None, "Type": None})
    plt.close(fig)
    text = buf.getvalue()
    text = text[text.index("<svg"):]
    text = re.sub(r"\s*<metadata>.*?</metadata>", "", text, flags=re.S)
    # SVG 2 links (href, not xlink:href: no second namespace), and matplotlib's style kept to plots
    text = text.replace(' xmlns:xlink="http://www.w3.org/1999/xlink"', "").replace("xlink:href=", "href=")
    return text.replace("<style type=\"text/css\">*{", "<style type=\"text/css\">svg *{").strip()


def _figure(width_px: float, height_px: float):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(width_px / 100, height_px / 100), dpi=100)
    fig.patch.set_alpha(0)
    plt.rcParams.update({"font.size": 8})
    return fig


def line_plot(series: Mapping[str, Sequence[tuple[float, float | None]]], hlines: Mapping[str, float | None] | None = None,
              xlabel: str = "", ylabel: str = "", width: int = 640, height: int = 260) -> str:
    """Lines with markers (one per finite value, per series) and dashed horizontal lines
    (``hlines``: label -> y), as an inline SVG; a note when nothing is finite."""
    hlines = {k: float(v) for k, v in (hlines or {}).items() if v is not None and math.isfinite(v)}
    good = {name: [(x, float(y)) for x, y in s if y is not None and math.isfinite(y)] for name, s in series.items()}
    if not any(good.values()):
        return NOTHING
    fig = _figure(width, height)
    ax = fig.add_axes((0.09, 0.16, 0.66, 0.8))
    ax.set_facecolor("#fafbfc")
    for k, (name, y) in enumerate(hlines.items()):
        ax.axhline(y, color="#6b7684", linestyle=(0, (5, 4)), linewidth=1, label=name, gid=f"hline{k}")
    for k, (name, pts) in enumerate(good.items()):
        if pts:
            xs, ys = zip(*pts)
            ax.plot(xs, ys, color=PALETTE[k % len(PALETTE)], linewidth=2, marker="o", markersize=5, label=name,
                    gid=f"values{k}")
    ax.set_ylim(bottom=0)
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, color="#e6e9ee")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, numpoints=1)
    return _svg(fig)


def distribution_plot(dists: Mapping[str, Sequence[float | None]], xlabel: str, threshold: float | None = None,
                      width: int = 760) -> str:
    """A box (quartiles, median) with every value as a dot, one row per label, as an inline SVG."""
    data = {k: np.asarray([v for v in vals if v is not None and math.isfinite(v)], float) for k, vals in dists.items()}
    data = {k: v for k, v in data.items() if v.size}
    if not data:
        return NO_ERRORS
    rows = len(data)
    fig = _figure(width, 26 * rows + 50)
    lab_w = min(0.42, (12 + 6.4 * max(len(k) for k in data)) / width)
    ax = fig.add_axes((lab_w, 38 / (26 * rows + 50), 0.97 - lab_w, 26 * rows / (26 * rows + 50)))
    rng = np.random.default_rng(0)
    names = list(data)
    for i, name in enumerate(names):
        v = data[name]
        y = rows - 1 - i
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        ax.plot([v.min(), v.max()], [y, y], color="#9aa4b1", linewidth=1, gid=f"range{i}")
        ax.add_patch(_box(q1, q3, y, gid=f"box{i}"))
        ax.plot([med, med], [y - 0.3, y + 0.3], color="#1d232b", linewidth=2, gid=f"median{i}")
        ax.plot(v, y + rng.uniform(-0.2, 0.2, v.size), linestyle="none", marker="o", markersize=3, color="#2f6fdb",
                alpha=0.55, gid=f"values{i}")
    if threshold is not None and math.isfinite(threshold):
        ax.axvline(threshold, color="#c23b2f", linestyle=(0, (5, 4)), linewidth=1, gid="threshold")
        ax.text(threshold, rows - 0.5, f" {threshold:g}", color="#c23b2f", va="top")
    ax.set_yticks(range(rows), list(reversed(names)))
    ax.set_ylim(-0.6, rows - 0.4)
    ax.set_xlim(left=0)
    ax.set_xlabel(xlabel)
    ax.grid(True, axis="x", color="#e6e9ee")
    return _svg(fig)


def _box(q1: float, q3: float, y: float, gid: str):
    from matplotlib.patches import Rectangle

    return Rectangle((q1, y - 0.3), max(q3 - q1, 1e-9), 0.6, facecolor="#dbe6fb", edgecolor="#2f6fdb", gid=gid)
