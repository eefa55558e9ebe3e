"""Schemas of tkc's input files: each check raises an :class:`~tkc.errors.InputError` whose one
sentence names the file, the field, what it holds and what is expected.

* :func:`check_demo_meta` - ``demo.json`` of a demonstration (:mod:`tkc.demo`);
* :func:`check_dataset_meta` - ``dataset.json`` of a dataset (:mod:`tkc.eval.dataset`);
* :func:`check_calibration` - a sensor calibration mapping (a demo's ``calibration``, a
  calibration file written by ``tkc calibrate``).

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


def check_calibration(cal: Any, path: Any, field: str = '"calibration"', fix: str = "re-run 'tkc calibrate'") -> None:
    """Types of a calibration mapping (its keys and values: tkc.geometry.SensorCalibration)."""
    if cal is None:
        return
    if not isinstance(cal, dict):
        raise field_error(path, field, cal, "an object with mm_per_px, center_px, axes, image_size", fix)
    m = cal.get("mm_per_px")
    if "mm_per_px" in cal and not (_is_number(m) and m > 0 or isinstance(m, list) and len(m) == 2
                                   and all(_is_number(x) and x > 0 for x in m)):
        raise field_error(path, f"{field}.mm_per_px", m, "a positive number or [mx, my] of positive numbers", fix)
    c = cal.get("center_px")
    if "center_px" in cal and not (isinstance(c, list) and len(c) == 2 and all(_is_number(x) for x in c)):
        raise field_error(path, f"{field}.center_px", c, "[u, v], two numbers", fix)
    a = cal.get("axes")
    if "axes" in cal and not (isinstance(a, list) and len(a) == 2 and all(
            isinstance(r, list) and len(r) == 2 and all(_is_number(x) for x in r) for r in a)):
        raise field_error(path, f"{field}.axes", a, "a 2x2 matrix [[a, b], [c, d]] of numbers", fix)
    s = cal.get("image_size")
    if "image_size" in cal and not (isinstance(s, list) and len(s) == 2 and all(
            isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in s)):
        raise field_error(path, f"{field}.image_size", s, "[height, width], two positive integers", fix)


def check_demo_meta(meta: Any, path: Any) -> dict[str, Any]:
    """Validate a parsed ``demo.json``; returns it."""
    fix = "fix it or re-record the demonstration with 'tkc demo'"
    from tkc.demo import FORMAT, VERSION

    meta = check_object(meta, path, "tkc demonstration", fix)
    check_format(meta, path, FORMAT, VERSION, fix, "tkc demonstration")
    for key in ("keypoints_uv", "gripper_width_mm"):
        if key not in meta:
            raise InputError(f"{str(path)!r} lacks the field \"{key}\"; {fix}")
    kp = meta["keypoints_uv"]
    if not (isinstance(kp, list) and kp and all(isinstance(p, list) and len(p) == 2 and all(_is_number(x) for x in p)
                                                for p in kp)):
        raise field_error(path, '"keypoints_uv"', kp, "a non-empty list of [u, v] pixel pairs of numbers", fix)
    w = meta["gripper_width_mm"]
    if not _is_number(w) or w < 0:
        raise field_error(path, '"gripper_width_mm"', w, "a finite number of millimetres >= 0", fix)
    for key in ("image", "background"):
        v = meta.get(key)
        if key in meta and not (isinstance(v, str) and v.strip() or key == "background" and v is None):
            raise field_error(path, f'"{key}"', v, "the file name of a PNG next to demo.json, e.g. \"goal.png\"", fix)
        if isinstance(v, str) and v.strip():  # next to demo.json: never an absolute path or '..'
            from tkc.fsutil import relative_inside

            relative_inside(v, f'{str(path)!r}: "{key}"', 'the file name of a PNG next to demo.json, e.g. "goal.png"')
    for key in ("task", "source", "created"):
        _optional_str(meta, path, key, fix)
    check_calibration(meta.get("calibration"), path, fix=fix)
    gel = meta.get("shape_calibration")
    if gel is not None:
        if not (isinstance(gel, dict) and isinstance(gel.get("id"), str) and gel["id"].strip()):
            raise field_error(path, '"shape_calibration"', gel,
                              'an object with the gel calibration\'s "id" (and "source", "created")', fix)
        for key in ("source", "created"):
            if key in gel and gel[key] is not None and not isinstance(gel[key], str):
                raise field_error(path, f'"shape_calibration".{key}', gel[key], "a string", fix)
    return meta


def check_dataset_meta(meta: Any, path: Any) -> dict[str, Any]:
    """Validate a parsed ``dataset.json``; returns it."""
    from tkc.eval.dataset import FORMAT, SOURCES, VERSION

    fix = "fix it or regenerate the dataset with 'tkc dataset'"
    meta = check_object(meta, path, "tkc dataset", fix)
    check_format(meta, path, FORMAT, VERSION, fix, "tkc dataset")
    _optional_str(meta, path, "task", fix)
    _optional_str(meta, path, "created", fix)
    if "source" in meta and meta["source"] not in SOURCES:
        raise field_error(path, '"source"', meta["source"], f"one of {', '.join(map(repr, SOURCES))}", fix)
    return meta
