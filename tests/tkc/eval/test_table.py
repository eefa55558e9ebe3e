"""tkc.eval.table's markdown writer: the one markdown table of tkc's tables and tools."""
from __future__ import annotations

from tkc.eval.table import markdown


def test_markdown_writes_floats_to_three_decimals_nan_empty_and_skips_private_keys():
    rows = [{"task": "gear", "err": 0.12345, "ok": True, "_hidden": 1}, {"task": "key", "err": float("nan"), "n": 3}]
    assert markdown(rows) == ("| task | err | ok | n |\n|---|---|---|---|\n"
                              "| gear | 0.123 | True |  |\n| key |  |  | 3 |\n")


def test_markdown_takes_the_columns_and_the_cell_format_it_is_given():
    rows = [{"a": 0.5, "b": "x"}]
    assert markdown(rows, columns=["b", "a"], fmt=str) == "| b | a |\n|---|---|\n| x | 0.5 |\n"
