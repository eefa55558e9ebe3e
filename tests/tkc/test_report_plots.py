"""tkc.report_plots: the report's plots as inline SVG, one mark per value, labels as escaped text."""
from __future__ import annotations

import math

from tkc.report_plots import NO_ERRORS, NOTHING, distribution_plot, line_plot


def _marks(svg: str, prefix: str) -> list[int]:
    """The number of marks (``<use>``) in each group of the SVG whose id starts with ``prefix``."""
    import xml.etree.ElementTree as ET

    ns = "{http://www.w3.org/2000/svg}"
    return [len(list(g.iter(ns + "use"))) for g in ET.fromstring(svg).iter(ns + "g")
            if g.get("id", "").startswith(prefix)]


def test_plots_are_svg_with_one_mark_per_value():
    svg = line_plot({"a": [(0, 1.0), (1, 0.5), (2, float("nan"))]}, {"tau": 0.25}, xlabel="iteration")
    assert svg.startswith("<svg") and _marks(svg, "values") == [2] and _marks(svg, "hline") == [0]
    assert ">tau<" in svg and ">iteration<" in svg and "xlink" not in svg  # labels as text, SVG 2 links
    d = distribution_plot({"x": [0.1, 0.2, 0.3], "y": [1.0]}, "mm", threshold=2.0)
    assert _marks(d, "values") == [3, 1] and len(_marks(d, "box")) == 2 and len(_marks(d, "threshold")) == 1
    assert "nothing to plot" in line_plot({"a": []})
    hostile = line_plot({"<script>alert(1)</script>": [(0, 1.0)]})
    assert "<script>" not in hostile and "&lt;script&gt;" in hostile  # matplotlib escapes every label


def test_non_finite_values_and_hlines_are_left_out():
    svg = line_plot({"a": [(0, None), (1, 2.0)], "b": [(0, math.inf)]}, {"tau": None, "max": math.nan, "ok": 1.0})
    assert _marks(svg, "values") == [1]  # series b has nothing finite: no line
    assert _marks(svg, "hline") == [0] and ">ok<" in svg and ">tau<" not in svg and ">max<" not in svg
    assert line_plot({"a": [(0, None)], "b": [(1, math.nan)]}) == NOTHING


def test_a_distribution_without_finite_values_is_a_note():
    assert distribution_plot({"x": [None, math.nan]}, "mm") == NO_ERRORS
    d = distribution_plot({"x": [0.1, None], "empty": []}, "mm", threshold=math.inf)
    assert _marks(d, "values") == [1] and _marks(d, "threshold") == []  # no row for "empty", no inf line
    assert "<metadata>" not in d and "<?xml" not in d
