"""The typed config schema (tkc/settings.py): checked at composition, one sentence per error, one
default per option."""
from __future__ import annotations

import dataclasses
from importlib import resources
from typing import Annotated

import pytest
import yaml
from fault_helpers import tiered

from tkc import registry, settings
from tkc.cli import main
from tkc.errors import ConfigError
from tkc.geometry import SensorCalibration
from tkc.settings import Range, check_options, plugin_options, validate_node


def run_cli(capsys, tmp_path, *overrides: str) -> tuple[int, list[str]]:
    code = main(["run", *overrides, f"hydra.run.dir={tmp_path / 'out'}"])
    return code, capsys.readouterr().err.strip().splitlines()


BAD_VALUES = [
    ("loop.tau_mm=-1", "tkc: error: loop.tau_mm must be > 0, got -1"),
    ("loop.tau_mm=abc", "tkc: error: loop.tau_mm must be a number > 0, got 'abc'"),
    ("descriptor.stride=1000", "tkc: error: descriptor.stride must be in [1, 64], got 1000"),
    ("seed=-1", "tkc: error: seed must be >= 0, got -1"),
    ("safety.max_step_deg=0", "tkc: error: safety.max_step_deg must be > 0, got 0"),
    ("correspondence.mutual=maybe", "tkc: error: correspondence.mutual must be true or false, got 'maybe'"),
    ("descriptor.channels=bgr", "tkc: error: descriptor.channels must be one of gray, rgb, got 'bgr'"),
    ("task.keypoints_uv=[[1,2,3]]", "tkc: error: task.keypoints_uv[0] must be a list of 2 values, got [1, 2, 3]"),
    ("sensor.calibration.mm_per_px=[0.06,-1]", "tkc: error: sensor.calibration.mm_per_px[1] must be > 0, got -1"),
    ("robot.slip={probability: 2}", "tkc: error: robot.slip.probability must be in [0, 1], got 2"),
]


@pytest.mark.parametrize("override, message", tiered(
    BAD_VALUES, [o for o, _ in BAD_VALUES],
    quick={"loop.tau_mm=abc", "descriptor.stride=1000", "descriptor.channels=bgr", "task.keypoints_uv=[[1,2,3]]"}))
def test_a_bad_value_is_refused_at_composition_in_one_sentence(capsys, tmp_path, override, message):
    code, err = run_cli(capsys, tmp_path, override)
    assert code == 2
    assert err == [message]
    assert not (tmp_path / "out" / "iterations.jsonl").exists()  # nothing ran


def test_the_python_api_refuses_the_same_values():
    from tkc_classic.sift import DenseSift

    with pytest.raises(ConfigError, match=r"^descriptor.stride must be in \[1, 64\], got 1000$"):
        DenseSift(stride=1000)


def test_loop_settings_combine_the_loop_and_safety_nodes():
    s = settings.LoopSettings.from_config({"tau_mm": 0.1}, {"max_step_mm": 3})
    assert (s.tau_mm, s.max_step_mm, s.max_iters) == (0.1, 3.0, 6)
    with pytest.raises(ConfigError, match="^safety has no option 'tau_mm'; its options are: max_step_mm, "):
        settings.LoopSettings.from_config({}, {"tau_mm": 0.1})


class ThirdParty:
    """A plugin that knows nothing of tkc.settings: plain type hints."""

    def __init__(self, cell_px: int = 8, gain: float = 1.0, mode: str = "fast", limit: Annotated[int, Range(le=9)] = 3):
        pass


def test_a_third_party_plugin_is_checked_from_its_signature():
    assert check_options(ThirdParty, {"cell_px": 4, "gain": 2}, "descriptor") == {"cell_px": 4, "gain": 2.0}
    with pytest.raises(ConfigError, match=r"^descriptor 'tp' has no option 'cel_px'; its options are: cell_px, gain, mode, limit$"):
        check_options(ThirdParty, {"cel_px": 4}, "descriptor", label="descriptor 'tp'")
    with pytest.raises(ConfigError, match=r"^descriptor.cell_px must be an integer, got 'x'$"):
        check_options(ThirdParty, {"cell_px": "x"}, "descriptor")
    with pytest.raises(ConfigError, match=r"^descriptor.limit must be <= 9, got 10$"):
        check_options(ThirdParty, {"limit": 10}, "descriptor")


def test_plugin_options_lists_defaults_and_ranges():
    from tkc_classic.sift import DenseSift

    o = plugin_options(DenseSift)
    assert o["stride"] == {"default": 4, "type": "an integer", "range": "in [1, 64]"}
    assert o["channels"]["default"] == "rgb"
    assert "initial_offset={x_mm: 5.0, z_mm: 5.0, theta_deg: 3.0}" in settings.format_options(registry.load("robot", "sim"))


def test_a_registered_node_is_validated_with_its_task_hints():
    @dataclasses.dataclass(frozen=True)
    class PipelineSettings:
        extra_keypoints: int = settings.opt(0, ge=0)

    saved = dict(settings.NODE_SCHEMAS)
    try:
        settings.register_node("pipeline", PipelineSettings)
        cfg = {"pipeline": {"extra_keypoints": 2}, "task": {"name": "t", "pipeline": {"extra_keypoints": -1}}}
        with pytest.raises(ConfigError, match=r"^task.pipeline.extra_keypoints must be >= 0, got -1$"):
            settings.validate(cfg)
        cfg["task"]["pipeline"] = {"extra_keypoints": 1}
        assert settings.validate(cfg).nodes["pipeline"] == PipelineSettings(2)
    finally:
        settings.NODE_SCHEMAS.clear()
        settings.NODE_SCHEMAS.update(saved)


def _yaml(path: str) -> dict:
    return yaml.safe_load((resources.files("tkc.conf") / path).read_text())


def _plain(v):
    if dataclasses.is_dataclass(v):
        v = dataclasses.asdict(v)
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


@pytest.mark.parametrize("kind", registry.KINDS)
def test_every_builtin_option_yaml_states_its_constructors_defaults(kind):
    """One default per option: a YAML may restate a default (to document it), never change it."""
    for f in (resources.files("tkc.conf") / kind).iterdir():
        if not f.name.endswith(".yaml"):
            continue
        node = yaml.safe_load(f.read_text())
        name = node.pop("name")
        node.pop("calibration", None)
        opts = plugin_options(registry.load(kind, name))
        for key, value in node.items():
            default = opts[key]["default"]
            if value == "???":  # a required option
                continue
            assert _plain(value) == _plain(default), f"{kind}/{f.name}: {key}: YAML {value!r} != constructor {default!r}"


def test_the_core_yaml_states_the_schemas_defaults():
    import importlib

    for m in settings.SCHEMA_MODULES:
        importlib.import_module(m)
    stated = {**_yaml("config.yaml"), **_yaml("eval.yaml")}
    nodes = [n for n in settings.NODE_SCHEMAS if n != "task"]
    assert {"loop", "safety", "eval"} <= set(nodes)
    for node in nodes:
        schema = settings.NODE_SCHEMAS[node]
        assert _plain(stated[node]) == _plain(schema()), f"{node}: the YAML and {schema.__name__} disagree"
    for sensor in ("sim", "replay", "gelsight_mini"):
        calib = _yaml(f"sensor/{sensor}.yaml")["calibration"]
        assert _plain(SensorCalibration.from_config(calib)) == _plain(SensorCalibration()), sensor


def test_tkc_plugins_shows_each_plugins_options_with_defaults(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out.splitlines()
    i = next(i for i, line in enumerate(out) if line.strip().startswith("sift "))
    assert out[i + 1].strip() == "options: bin_size=6 (in [1, 32]) stride=4 (in [1, 64]) blur_sigma=1.0 (>= 0) channels=rgb"


def test_tkc_eval_checks_its_node_too(capsys, tmp_path):
    assert main(["eval", "eval.gross_mm=-1", f"hydra.run.dir={tmp_path / 'out'}"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["tkc: error: eval.gross_mm must be > 0, got -1"]


def test_a_refused_configuration_in_a_sweep_is_recorded_with_its_overrides(capsys, tmp_path):
    import json

    assert main(["run", "-m", "loop.tau_mm=-1,-2", f"hydra.sweep.dir={tmp_path / 'sweep'}"]) == 1
    s = json.loads((tmp_path / "sweep" / "0" / "summary.json").read_text())
    assert s["status"] == "error" and s["error"] == "loop.tau_mm must be > 0, got -1"
    assert s["overrides"] == ["loop.tau_mm=-1"] and s["choices"]["task"] == "gear"


def test_a_factory_without_a_signature_is_not_checked():
    assert check_options(dict, {"anything": 1}, "solver") == {"anything": 1}


def test_settings_give_every_node_below_the_cli_as_a_typed_object():
    from tkc_testing import compose

    from tkc.pipeline import ConfidenceSettings, PipelineSettings

    s = settings.validate(compose(["task=block", "seed=4", "pipeline.min_ncc=0.3", "++task.pipeline.extra_keypoints=0",
                                   "descriptor.stride=8", "safety.max_step_mm=3"]))
    assert settings.validate(s) is s  # already checked: returned as it is
    assert s.seed == 4 and isinstance(s.loop, settings.LoopSettings) and s.loop.max_step_mm == 3.0
    assert isinstance(s.task, settings.TaskConfig) and s.task.name == "block" and s.task.object
    assert isinstance(s.eval, settings.EvalConfig) and s.eval == settings.EvalConfig()  # not an eval config: defaults
    assert isinstance(s.pipeline, PipelineSettings) and isinstance(s.confidence, ConfidenceSettings)
    assert s.pipeline.min_ncc == 0.3 and s.pipeline.extra_keypoints == 0  # the task's hint applied ...
    assert s.nodes["pipeline"].extra_keypoints == 8  # ... to the node as configured
    d = s.plugin("descriptor")
    assert isinstance(d, settings.PluginChoice) and (d.kind, d.name) == ("descriptor", "sift") and d.options["stride"] == 8
    assert d.options == s.plugins["descriptor"] and d.as_config() == {"name": "sift", **d.options}
    assert "calibration" not in s.plugin("sensor").options and isinstance(s.calibration, SensorCalibration)
    assert sorted(s.choices) == sorted(registry.KINDS) and s.viz == {"observers": []} and s.dataset is None
    with pytest.raises(ConfigError, match=r"^the solver config has no 'name'; set solver=NAME \(one of: .*ransac"):
        settings.Settings().plugin("solver")


def test_a_plugin_choice_gives_its_own_name_option_back_as_configured():
    c = settings.PluginChoice("descriptor", "dino", {"name": "dino_vits8", "stride": 4})
    assert c.as_config() == {"name": "dino", settings.NAME_OPTION: "dino_vits8", "stride": 4}


def test_an_eval_config_gives_its_node_and_dataset(tmp_path):
    from tkc_testing import compose

    s = settings.validate(compose([f"dataset={tmp_path}", "eval.figures=0", "eval.cache_dir=null"], config_name="eval"))
    assert s.dataset == str(tmp_path) and s.eval.figures == 0 and s.eval.cache_dir is None
