"""tkc.eval.generate: what it refuses before building anything, and the renderer provenance it records
(a dataset generated end to end is tests/tkc/eval/test_dataset.py's and test_commands.py's)."""
from __future__ import annotations

import pytest

from tkc.errors import ConfigError
from tkc.testing import assert_says
from tkc.eval import generate as generate_module
from tkc.eval.generate import generate, renderer_info


@pytest.fixture(autouse=True)
def _no_git(monkeypatch):
    """renderer_info asks git for the simulator's last commit in a checkout: a subprocess, which a
    fast test may not spawn; the commit is replaced by a fixed string (the rest is real)."""
    monkeypatch.setattr(generate_module, "_git_commit", lambda path: "abc1234 2026-12-20T00:00:00+00:00")


@pytest.mark.parametrize("trials", [0, -3])
def test_fewer_than_one_trial_is_refused(tmp_path, trials):
    with pytest.raises(ConfigError) as e:
        generate({}, tmp_path / "out", trials)
    assert_says(e, key="--trials", value=trials, allowed=">= 1")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kw", [{"range_mm": -1.0}, {"theta_deg": -0.5}])
def test_negative_half_ranges_are_refused(tmp_path, kw):
    with pytest.raises(ConfigError) as e:
        generate({}, tmp_path / "out", 5, **kw)
    flag = {"range_mm": "--range-mm", "theta_deg": "--theta-deg"}[next(iter(kw))]
    assert_says(e, key=flag, value=next(iter(kw.values())), allowed=">= 0", says="half-ranges")


class Renderer:
    version = "2.1"


class Sensor:
    def __init__(self, renderer=None):
        self.renderer = renderer


def test_renderer_info_names_the_sensor_its_renderer_and_options_without_the_calibration():
    info = renderer_info(Sensor(Renderer()), {"noise": 0.5, "calibration": {"mm_per_px": 0.06}})
    assert info["sensor"] == f"{__name__}.Sensor"
    assert info["renderer"] == f"{__name__}.Renderer"
    assert info["renderer_version"] == "2.1"
    assert info["options"] == {"noise": 0.5}
    assert info["package"].startswith(__name__.split(".")[0])
    assert info.get("sim_commit", "abc1234 2026-12-20T00:00:00+00:00") == "abc1234 2026-12-20T00:00:00+00:00"


def test_renderer_info_of_a_sensor_without_a_renderer():
    info = renderer_info(Sensor(), {})
    assert "renderer" not in info and "renderer_version" not in info and info["options"] == {}
