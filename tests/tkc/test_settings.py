"""The typed config schema (tkc/settings.py): checked at composition, one sentence per error, one
default per option."""
from __future__ import annotations

import dataclasses
import inspect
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
from tkc.testing import assert_says


def run_cli(capsys, tmp_path, *overrides: str) -> tuple[int, list[str]]:
    code = main(["run", *overrides, f"hydra.run.dir={tmp_path / 'out'}"])
    return code, capsys.readouterr().err.strip().splitlines()


BAD_VALUES = [
    ("loop.tau_mm=-1", "tkc: error: loop.tau_mm must be > 0, got -1"),
    ("loop.tau_mm=abc", "tkc: error: loop.tau_mm must be a number > 0, got 'abc'"),
    ("descriptor.stride=1000", "tkc: error: descriptor.stride must be in [1, 64], got 1000"),
    ("seed=-1", "tkc: error: seed must be in [0, 4294967296), got -1"),
    ("seed=1180591620717411303424", "tkc: error: seed must be in [0, 4294967296), got 1180591620717411303424"),
    ("loop.tau_mm=inf", "tkc: error: loop.tau_mm must be a finite number > 0, got inf"),
    ("safety.max_step_deg=0", "tkc: error: safety.max_step_deg must be > 0, got 0"),
    ("correspondence.mutual=maybe", "tkc: error: correspondence.mutual must be true or false, got 'maybe'"),
    ("descriptor.channels=bgr", "tkc: error: descriptor.channels must be one of gray, rgb, got 'bgr'"),
    ("task.keypoints_uv=[[1,2,3]]", "tkc: error: task.keypoints_uv[0] must be a list of 2 values, got [1, 2, 3]"),
    ("sensor.calibration.mm_per_px=[0.06,-1]", "tkc: error: sensor.calibration.mm_per_px[1] must be > 0, got -1"),
    ("robot.slip={probability: 2}", "tkc: error: robot.slip.probability must be in [0, 1], got 2"),
]


@pytest.mark.parametrize("override, message", tiered(
    BAD_VALUES, [o for o, _ in BAD_VALUES],
    quick={"loop.tau_mm=abc", "descriptor.stride=1000", "descriptor.channels=bgr", "task.keypoints_uv=[[1,2,3]]",
           "loop.tau_mm=inf"}))
def test_a_bad_value_is_refused_at_composition_in_one_sentence(capsys, tmp_path, override, message):
    code, err = run_cli(capsys, tmp_path, override)
    assert code == 2
    assert err == [f"{message} (from the override {override})"]  # the key, its value, what is allowed, its source
    assert not (tmp_path / "out" / "iterations.jsonl").exists()  # nothing ran


def test_a_bad_value_from_a_file_names_the_file(capsys, tmp_path):
    exp = tmp_path / "conf" / "experiment"
    exp.mkdir(parents=True)
    (exp / "mine.yaml").write_text("# @package _global_\nloop:\n  tau_mm: -3\n")
    code, err = run_cli(capsys, tmp_path, "+experiment=mine", "--config-dir", str(tmp_path / "conf"))
    assert code == 2
    assert err == [f"tkc: error: loop.tau_mm must be > 0, got -3 (from {exp / 'mine.yaml'})"]
    code, err = run_cli(capsys, tmp_path, "+experiment=mine", "--config-dir", str(tmp_path / "conf"), "loop.tau_mm=-4")
    assert err == ["tkc: error: loop.tau_mm must be > 0, got -4 (from the override loop.tau_mm=-4)"]  # the last wins
    code, err = run_cli(capsys, tmp_path, "+experiment=stress", "robot.slip.probability=5")  # stress.yaml sets it too
    assert err == ["tkc: error: robot.slip.probability must be in [0, 1], got 5 (from the override robot.slip.probability=5)"]


def test_a_checked_plugin_choice_is_built_without_a_second_check(monkeypatch):
    from tkc import validation
    from tkc_classic.sift import DenseSift

    calls = []
    real = validation.check_options
    monkeypatch.setattr(validation, "check_options", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    monkeypatch.setattr(registry, "check_options", validation.check_options)
    d = registry.build("descriptor", settings.PluginChoice("descriptor", "sift", {"stride": 8}))
    assert isinstance(d, DenseSift) and d.stride == 8 and calls == []  # checked once, by settings.validate
    registry.build("descriptor", {"name": "sift", "stride": 8})
    assert calls == ["descriptor"]  # a plain mapping: checked once, in registry.build, not again by @checked
    DenseSift(stride=8)
    assert calls == ["descriptor", "descriptor"]  # the Python API: checked by @checked


def test_the_python_api_refuses_the_same_values():
    from tkc_classic.sift import DenseSift

    with pytest.raises(ConfigError) as e:
        DenseSift(stride=1000)
    assert_says(e, key="descriptor.stride", value=1000, allowed="in [1, 64]")


def test_loop_settings_combine_the_loop_and_safety_nodes():
    s = settings.LoopSettings.from_config({"tau_mm": 0.1}, {"max_step_mm": 3})
    assert (s.tau_mm, s.max_step_mm, s.max_iters) == (0.1, 3.0, 6)
    with pytest.raises(ConfigError) as e:
        settings.LoopSettings.from_config({}, {"tau_mm": 0.1})
    assert_says(e, key="safety", says=["has no option 'tau_mm'", "its options are: max_step_mm, "])


class ThirdParty:
    """A plugin that knows nothing of tkc.settings: plain type hints."""

    def __init__(self, cell_px: int = 8, gain: float = 1.0, mode: str = "fast", limit: Annotated[int, Range(le=9)] = 3):
        pass


def test_a_third_party_plugin_is_checked_from_its_signature():
    assert check_options(ThirdParty, {"cell_px": 4, "gain": 2}, "descriptor") == {"cell_px": 4, "gain": 2.0}
    with pytest.raises(ConfigError) as e:
        check_options(ThirdParty, {"cel_px": 4}, "descriptor", label="descriptor 'tp'")
    assert_says(e, key="descriptor 'tp'", says=["has no option 'cel_px'", "its options are: cell_px, gain, mode, limit"])
    with pytest.raises(ConfigError) as e:
        check_options(ThirdParty, {"cell_px": "x"}, "descriptor")
    assert_says(e, key="descriptor.cell_px", value="x", allowed="an integer")
    with pytest.raises(ConfigError) as e:
        check_options(ThirdParty, {"limit": 10}, "descriptor")
    assert_says(e, key="descriptor.limit", value=10, allowed="<= 9")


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
        with pytest.raises(ConfigError) as e:
            settings.validate(cfg)
        assert_says(e, key="task.pipeline.extra_keypoints", value=-1, allowed=">= 0")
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


def _python_defaults(group: str, name: str) -> dict:
    """What a built-in YAML ``<group>/<name>.yaml`` must not restate: the plugin's constructor
    defaults (a sensor's calibration: SensorCalibration's), or the observer's (viz)."""
    from tkc import events

    if group == "viz":
        return {k: o["default"] for k, o in plugin_options(events.available()[name].load()).items()}
    out = {k: o["default"] for k, o in plugin_options(registry.load(group, name)).items()}
    if group == "sensor":
        out["calibration"] = SensorCalibration()
    return out


def _target(group: str, name: str, node: dict) -> str:
    """The plugin (or observer) a built-in YAML option configures: its own name, or for a preset
    (``descriptor/dino_vits16.yaml``) the plugin its ``name:`` selects."""
    if group == "viz":
        return node["observers"][0]
    return str(node.get("name", name))


def _builtin_option_yamls() -> list[tuple[str, str]]:
    return sorted((g, f.name[: -len(".yaml")]) for g in (*registry.KINDS, "viz")
                  for f in (resources.files("tkc.conf") / g).iterdir() if f.name.endswith(".yaml"))


def test_no_builtin_yaml_restates_a_python_default():
    """Defaults live in Python only (constructor or dataclass): a built-in YAML selects and
    overrides; a key whose value equals the Python default fails, naming the file and the key."""
    import importlib

    for m in settings.SCHEMA_MODULES:
        importlib.import_module(m)
    restated = []
    for group, name in _builtin_option_yamls():
        node = _yaml(f"{group}/{name}.yaml") or {}
        if group == "viz" and not node.get("observers"):
            continue  # viz=none: a selection, no observer options
        defaults = _python_defaults(group, _target(group, name, node))
        for key, value in node.items():
            if key in ("defaults", "name", "observers"):
                continue
            if key in defaults and value != "???" and _plain(value) == _plain(defaults[key]):
                restated.append(f"conf/{group}/{name}.yaml: {key}")
    for f in ("config.yaml", "eval.yaml"):
        for node, values in _yaml(f).items():
            schema = settings.NODE_SCHEMAS.get(node)
            if schema is None or node == "task" or not isinstance(values, dict):
                continue
            fields = {fl.name: getattr(schema(), fl.name) for fl in dataclasses.fields(schema)}
            restated += [f"conf/{f}: {node}.{k}" for k, v in values.items()
                         if k in fields and _plain(v) == _plain(fields[k])]
    assert restated == [], "these YAML keys restate their Python default (drop them): " + "; ".join(restated)


def test_every_builtin_option_yaml_lists_its_generated_defaults_node():
    for group, name in _builtin_option_yamls():
        node = _yaml(f"{group}/{name}.yaml") or {}
        if group == "viz" and not node.get("observers"):
            continue
        target = _target(group, name, node)
        assert f"/tkc_defaults/{group}/{target}@_here_" in node.get("defaults", []), f"conf/{group}/{name}.yaml"


@pytest.mark.parametrize("group, name", [o for o in _builtin_option_yamls() if o != ("viz", "none")])
def test_the_composed_config_holds_every_constructor_option_with_its_default(group, name):
    """``tkc run --cfg job`` and the run folder's config.yaml still show every option: the
    generated node holds each constructor option (its own ``name`` as ``name_``; required ones as
    ``???``) at its default, unless the YAML overrides it deliberately."""
    from tkc_testing import compose

    node = compose([f"{group}={name}"])[group]
    stated = _yaml(f"{group}/{name}.yaml") or {}
    defaults = _python_defaults(group, _target(group, name, stated))
    assert set(defaults) <= set(node), f"{group}={name}: missing {sorted(set(defaults) - set(node))}"
    for key, default in defaults.items():
        want = stated[key] if key in stated else ("???" if default is inspect.Parameter.empty else default)
        assert _plain(node[key]) == _plain(want), f"{group}={name}: {key} = {node[key]!r}, Python default {default!r}"
    if group in registry.KINDS:
        assert node["name"] == _target(group, name, stated)


def test_the_composed_config_holds_every_core_field_with_its_dataclass_default():
    from tkc_testing import compose

    from tkc.app import compose as app_compose

    run, ev = compose([]), app_compose("eval", [])
    nodes = [n for n in settings.NODE_SCHEMAS if n != "task"]
    assert {"loop", "safety", "pipeline", "confidence", "eval"} <= set(nodes)
    for node in nodes:
        cfg = ev if node == "eval" else run
        assert _plain(cfg[node]) == _plain(settings.NODE_SCHEMAS[node]()), node
        assert node == "eval" or _plain(ev[node]) == _plain(run[node]), f"eval's {node} differs from run's"
    for sensor in ("sim", "replay", "gelsight_mini"):
        calib = compose([f"sensor={sensor}"])["sensor"]["calibration"]
        assert _plain(SensorCalibration.from_config(calib)) == _plain(SensorCalibration()), sensor


def test_tkc_plugins_shows_each_plugins_options_with_defaults(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out.splitlines()
    i = next(i for i, line in enumerate(out) if line.strip().startswith("sift "))
    assert out[i + 1].strip() == "options: bin_size=6 (in [1, 32]) stride=4 (in [1, 64]) blur_sigma=1.0 (>= 0) channels=rgb pooling=opencv"


def test_tkc_eval_checks_its_node_too(capsys, tmp_path):
    assert main(["eval", "eval.gross_mm=-1", f"hydra.run.dir={tmp_path / 'out'}"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "tkc: error: eval.gross_mm must be > 0, got -1 (from the override eval.gross_mm=-1)"]


def test_a_refused_configuration_in_a_sweep_is_recorded_with_its_overrides(capsys, tmp_path):
    import json

    assert main(["run", "-m", "loop.tau_mm=-1,-2", f"hydra.sweep.dir={tmp_path / 'sweep'}"]) == 1
    s = json.loads((tmp_path / "sweep" / "0" / "summary.json").read_text())
    assert s["status"] == "error" and s["error"] == "loop.tau_mm must be > 0, got -1 (from the override loop.tau_mm=-1)"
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
    assert isinstance(d, settings.PluginChoice) and (d.kind, d.name) == ("descriptor", "contact") and d.options["stride"] == 8
    assert d.options == s.plugins["descriptor"] and d.as_config() == {"name": "contact", **d.options}
    assert "calibration" not in s.plugin("sensor").options and isinstance(s.calibration, SensorCalibration)
    assert sorted(s.choices) == sorted(registry.KINDS) and s.viz == {"observers": []} and s.dataset is None
    with pytest.raises(ConfigError) as e:
        settings.Settings().plugin("solver")
    assert_says(e, key="solver", says=["has no 'name'", "set solver=NAME", "ransac", "two_point"])


def test_a_plugin_choice_gives_its_own_name_option_back_as_configured():
    c = settings.PluginChoice("descriptor", "dino", {"name": "dino_vits8", "stride": 4})
    assert c.as_config() == {"name": "dino", settings.NAME_OPTION: "dino_vits8", "stride": 4}


def test_an_eval_config_gives_its_node_and_dataset(tmp_path):
    from tkc_testing import compose

    s = settings.validate(compose([f"dataset={tmp_path}", "eval.figures=0", "eval.cache_dir=null"], config_name="eval"))
    assert s.dataset == str(tmp_path) and s.eval.figures == 0 and s.eval.cache_dir is None


# ---- bounded values: floats are finite unless a range allows infinity -------------------------------

@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_a_float_must_be_finite_with_or_without_a_range(value):
    with pytest.raises(ConfigError) as e:
        settings.check_value("x", value, float)
    assert_says(e, key="x", value=value, allowed="a finite number")
    with pytest.raises(ConfigError) as e:
        settings.check_value("x", value, float, Range(gt=0))
    assert_says(e, key="x", value=value, allowed="a finite number > 0")
    with pytest.raises(ConfigError) as e:
        settings.check_value("x", [1.0, value], list[float])
    assert_says(e, key="x[1]", value=value, allowed="a finite number")
    with pytest.raises(ConfigError) as e:
        settings.check_value("x", value, Annotated[float, Range(ge=0)])
    assert_says(e, key="x", value=value, allowed="a finite number >= 0")


def test_a_range_may_allow_infinity_but_never_nan():
    inf = float("inf")
    assert settings.check_value("x", inf, float, Range(gt=0, allow_inf=True)) == inf
    assert settings.check_value("x", inf, Annotated[float, Range(allow_inf=True)]) == inf
    with pytest.raises(ConfigError) as e:
        settings.check_value("x", float("nan"), float, Range(gt=0, allow_inf=True))
    assert_says(e, key="x", value=float("nan"), allowed="a finite number > 0")

    @dataclasses.dataclass
    class Node:
        limit: float = settings.opt(1.0, "a limit; inf = none", gt=0, allow_inf=True)
        step: float = settings.opt(1.0, "a step", gt=0)

    assert validate_node(Node, {"limit": inf}, "n").limit == inf
    with pytest.raises(ConfigError) as e:
        validate_node(Node, {"step": inf}, "n")
    assert_says(e, key="n.step", value=inf, allowed="a finite number > 0")


def test_an_integer_given_as_a_huge_float_is_no_integer():
    assert settings.check_value("n", 6.0, int) == 6
    assert settings.check_value("n", 2.0**53, int) == 2**53
    with pytest.raises(ConfigError) as e:
        settings.check_value("n", 1e308, int)
    assert_says(e, key="n", value=1e308, allowed="an integer")


def test_the_core_float_options_are_finite():
    """Every float of the core nodes refuses inf (none of them means 'no limit')."""
    from tkc.pipeline import ConfidenceSettings, PipelineSettings

    checked = 0
    for schema in (settings.LoopConfig, settings.SafetyConfig, settings.EvalConfig, PipelineSettings, ConfidenceSettings):
        for f in dataclasses.fields(schema):
            if f.type in (float, "float"):
                with pytest.raises(ConfigError) as e:
                    validate_node(schema, {f.name: float("inf")}, "node")
                assert_says(e, key=f"node.{f.name}", value=float("inf"), allowed="a finite number")
                checked += 1
    assert checked >= 20
