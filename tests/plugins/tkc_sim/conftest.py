"""Helpers for the simulator tests: a sensor + robot pair sharing one world."""
from __future__ import annotations

from typing import Any

import pytest

from tkc.geometry import SensorCalibration
from tkc.registry import BuildContext, build

BLOCK = {"kind": "block", "width_mm": 18.0, "height_mm": 30.0, "top_mm": 3.5}


def make_rig(obj: dict[str, Any] | None = None, seed: int = 0, sensor: dict | None = None, robot: dict | None = None):
    """(sensor, robot) of the registered ``sim`` plugins on one world."""
    ctx = BuildContext(task={"name": "t", "object": dict(obj or BLOCK)}, seed=seed, calibration=SensorCalibration())
    s = build("sensor", {"name": "sim", **(sensor or {})}, ctx)
    r = build("robot", {"name": "sim", **(robot or {})}, ctx)
    return s, r


@pytest.fixture
def rig():
    return make_rig
