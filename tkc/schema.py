"""Schemas of tkc's input files: each check raises an :class:`~tkc.errors.InputError` whose one
sentence names the file, the field, what it holds and what is expected.

* ``check_demo_meta`` in :mod:`tkc.demo` - ``demo.json`` of a demonstration;
* ``check_dataset_meta`` in :mod:`tkc.eval.dataset` - ``dataset.json`` of a dataset.

A calibration (a demo's ``calibration``) is checked by its config schema, the one formatter's
sentence naming the file (:func:`tkc.demo.demo_calibration`, :class:`tkc.geometry.SensorCalibration`).

``trials.csv`` rows are checked where they are read (:func:`tkc.eval.dataset.read_dataset`).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from tkc.errors import InputError


def _holds(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return f"{str(v).lower()} (a boolean)"
    if isinstance(v, str):
        r = repr(v) if len(v) <= 40 else repr(v[:40] + "...")
        return f"{r} (a string)"
    if isinstance(v, (int, float)):
        return f"{v!r} (a number)"
    if isinstance(v, list):
        return f"a list of {len(v)} item(s)"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def field_error(path: Any, field: str, value: Any, expected: str, fix: str = "fix or re-record it") -> InputError:
    return InputError(f"{str(path)!r}: {field} holds {_holds(value)}; expected {expected} ({fix})")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def check_object(meta: Any, path: Any, what: str, fix: str) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise InputError(f"{str(path)!r} holds {_holds(meta)}, not a JSON object; expected a {what} ({fix})")
    return meta


def check_format(meta: Mapping[str, Any], path: Any, fmt: str, version: int, fix: str, what: str) -> int:
    """``format`` must be ``fmt``; ``version`` an integer in [1, version] (newer: upgrade tkc)."""
    if meta.get("format") != fmt:
        raise field_error(path, '"format"', meta.get("format"), f'"{fmt}": this is not a {what}', fix)
    v = meta.get("version")
    if isinstance(v, bool) or not isinstance(v, int):
        raise field_error(path, '"version"', v, f"an integer format version such as {version}", fix)
    if v < 1:
        raise field_error(path, '"version"', v, f"a format version from 1 to {version}", fix)
    if v > version:
        raise InputError(f"{str(path)!r} has format version {v}, newer than this tkc understands ({version}); "
                         f"upgrade tkc")
    return v


def _optional_str(meta: Mapping[str, Any], path: Any, key: str, fix: str) -> None:
    if key in meta and meta[key] is not None and not isinstance(meta[key], str):
        raise field_error(path, f'"{key}"', meta[key], "a string", fix)
