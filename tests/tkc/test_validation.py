"""The whole config checked once (tkc/validation.py): :func:`validate` gives the typed
:class:`Settings` that code below the CLI reads."""
from __future__ import annotations

import pytest

from tkc import registry, settings, validation
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration


def test_settings_give_every_node_below_the_cli_as_a_typed_object():
    from tkc_testing import compose

    from tkc.pipeline import ConfidenceSettings, PipelineSettings

    s = validation.validate(compose(["task=block", "seed=4", "pipeline.min_ncc=0.3", "++task.pipeline.extra_keypoints=0",
                                   "descriptor.stride=8", "safety.max_step_mm=3"]))
    assert validation.validate(s) is s  # already checked: returned as it is
    assert s.seed == 4 and isinstance(s.loop, settings.LoopSettings) and s.loop.max_step_mm == 3.0
    assert isinstance(s.task, settings.TaskConfig) and s.task.name == "block" and s.task.object
    assert isinstance(s.eval, settings.EvalConfig) and s.eval == settings.EvalConfig()  # not an eval config: defaults
    assert isinstance(s.pipeline, PipelineSettings) and isinstance(s.confidence, ConfidenceSettings)
    assert s.pipeline.min_ncc == 0.3 and s.pipeline.extra_keypoints == 0  # the task's hint applied ...
    assert s.nodes["pipeline"].extra_keypoints == 8  # ... to the node as configured
    d = s.plugin("descriptor")
    assert isinstance(d, validation.PluginChoice) and (d.kind, d.name) == ("descriptor", "contact") and d.options["stride"] == 8
    assert d.options == s.plugins["descriptor"] and d.as_config() == {"name": "contact", **d.options}
    assert "calibration" not in s.plugin("sensor").options and isinstance(s.calibration, SensorCalibration)
    assert sorted(s.choices) == sorted(registry.KINDS) and s.viz == {"observers": []} and s.dataset is None
    with pytest.raises(ConfigError, match=r"^the solver config has no 'name'; set solver=NAME \(one of: .*ransac"):
        validation.Settings().plugin("solver")


def test_a_plugin_choice_gives_its_own_name_option_back_as_configured():
    c = validation.PluginChoice("descriptor", "dino", {"name": "dino_vits8", "stride": 4})
    assert c.as_config() == {"name": "dino", settings.NAME_OPTION: "dino_vits8", "stride": 4}


def test_an_eval_config_gives_its_node_and_dataset(tmp_path):
    from tkc_testing import compose

    s = validation.validate(compose([f"dataset={tmp_path}", "eval.figures=0", "eval.cache_dir=null"], config_name="eval"))
    assert s.dataset == str(tmp_path) and s.eval.figures == 0 and s.eval.cache_dir is None
