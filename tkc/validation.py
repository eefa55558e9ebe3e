"""The whole composed config checked once: :func:`validate` returns the :class:`Settings` that
code below the CLI reads (``settings.loop``, ``.task``, ``.pipeline``, ``.plugin(kind)``,
``.calibration`` ...); :func:`settings_of` checks a plain config given to the Python API.

It sits above the schema (:mod:`tkc.settings`: node dataclasses, ranges, option checks), the
registry (the selected plugins' constructors) and the sensor profiles (the calibration), which is
why it is not part of :mod:`tkc.settings` (that module is below :mod:`tkc.geometry`).
"""
from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

from tkc import registry
from tkc.errors import ConfigError
from tkc.profiles import sensor_geometry  # sensor.profile: the calibration's defaults
from tkc.settings import (NODE_SCHEMAS, SCHEMA_MODULES, SEED_RANGE, TASK_HINTS, ConfidenceSettings, EvalConfig,
                          LoopConfig, LoopSettings, PipelineSettings, SafetyConfig, TaskConfig, _disp, _plain,
                          check_options, check_value, validate_node)

__all__ = ["PluginChoice", "Settings", "validate", "settings_of", "config_seed"]


# ----------------------------------------------------------------------------------------------
# the whole config


@dataclass(frozen=True)
class PluginChoice:
    """The plugin selected for one kind (``descriptor=sift``): its name and its options, checked
    against its constructor (:func:`check_options`; the plugin's own ``name`` option as ``name``)."""

    kind: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)

    def as_config(self) -> dict[str, Any]:
        """The config node again (``{"name": NAME, **options}``), as :func:`tkc.registry.build` takes it."""
        return {"name": self.name, **{_disp(k): v for k, v in self.options.items()}}


@dataclass
class Settings:
    """A composed config, checked once (:func:`validate`): what code below the CLI reads.

    Attributes:
        seed: the run's seed (>= 0).
        loop: the ``loop`` and ``safety`` nodes (:class:`LoopSettings`).
        choices: kind -> the selected :class:`PluginChoice` (read with :meth:`plugin`).
        calibration: the sensor's :class:`~tkc.geometry.SensorCalibration` (None without a sensor node).
        nodes: node name -> its dataclass as configured (``task``, ``eval``, ``pipeline`` ...).
        effective: the nodes a task may override (``pipeline``, ``confidence``), hints applied.
        plugins: kind -> the checked options (as in :attr:`choices`).
        viz: the ``viz`` node (observers and their options; checked when they are built).
        dataset: ``tkc eval``'s dataset folder (None elsewhere).
    """

    seed: int = 0
    loop: LoopSettings = field(default_factory=LoopSettings)
    nodes: dict[str, Any] = field(default_factory=dict)
    plugins: dict[str, dict[str, Any]] = field(default_factory=dict)
    calibration: Any = None
    choices: dict[str, PluginChoice] = field(default_factory=dict)
    effective: dict[str, Any] = field(default_factory=dict)
    viz: dict[str, Any] = field(default_factory=dict)
    dataset: Optional[str] = None

    @property
    def task(self) -> TaskConfig:
        """The ``task`` node (defaults when the config has none)."""
        return self.nodes.get("task") or TaskConfig()

    @property
    def eval(self) -> EvalConfig:
        """The ``eval`` node (``tkc eval``; defaults when the config has none)."""
        return self.nodes.get("eval") or EvalConfig()

    @property
    def pipeline(self) -> "PipelineSettings":
        """The ``pipeline`` node with the task's ``pipeline:`` hints applied."""
        return self.effective["pipeline"]

    @property
    def confidence(self) -> "ConfidenceSettings":
        """The ``confidence`` node with the task's ``confidence:`` hints applied."""
        return self.effective["confidence"]

    def plugin(self, kind: str) -> PluginChoice:
        """The selected plugin of ``kind``; a ConfigError if the config selects none."""
        if kind not in self.choices:
            raise ConfigError(f"the {kind} config has no 'name'; set {kind}=NAME (one of: "
                              f"{', '.join(registry.names(kind))})")
        return self.choices[kind]


def validate(cfg: Settings | Mapping[str, Any]) -> Settings:
    """Check a composed config (``tkc run`` / ``tkc eval``) and return its typed objects.

    Checks ``seed``, every node in :data:`NODE_SCHEMAS` that the config has (``task.<node>``
    hints against the node's schema, partially), the sensor ``calibration`` and every plugin
    group's options against the selected plugin's constructor.

    A :class:`Settings` is returned as it is (it was checked when it was made).

    Raises:
        ConfigError: one sentence naming the first bad key and what it allows.
    """
    if isinstance(cfg, Settings):
        return cfg
    for m in SCHEMA_MODULES:
        importlib.import_module(m)
    c = _plain(cfg)
    s = Settings()
    if "seed" in c:
        s.seed = check_value("seed", c["seed"], int, SEED_RANGE)
    for name, schema in NODE_SCHEMAS.items():
        if name in c:
            s.nodes[name] = validate_node(schema, c[name], name)
    task = c.get("task") or {}
    for name in TASK_HINTS:  # the node as the pipeline reads it: the task's hints override its keys
        if name not in NODE_SCHEMAS:
            continue
        hints = (task.get(name) if isinstance(task, AbcMapping) else None) or {}
        if hints:
            validate_node(NODE_SCHEMAS[name], hints, f"task.{name}", partial=True)  # a bad hint named as such
        s.effective[name] = validate_node(NODE_SCHEMAS[name], {**dict(c.get(name) or {}), **dict(hints)}, name)
    viz = c.get("viz")
    s.viz = dict(viz) if isinstance(viz, AbcMapping) else {}
    s.dataset = c.get("dataset")
    s.loop = LoopSettings(**dataclasses.asdict(s.nodes.get("loop", LoopConfig())),
                          **dataclasses.asdict(s.nodes.get("safety", SafetyConfig())))
    for kind in registry.KINDS:
        node = c.get(kind)
        if node is None:
            continue
        if not isinstance(node, AbcMapping) or "name" not in node:
            raise ConfigError(f"the {kind} config has no 'name'; set {kind}=NAME (one of: "
                              f"{', '.join(registry.names(kind))})")
        opts = {k: v for k, v in node.items() if k != "name"}
        if kind == "sensor":
            s.calibration = sensor_geometry(node)  # a sensor that declares no geometry: one sentence
            opts.pop("profile", None), opts.pop("calibration", None)
        factory = registry.load(kind, str(node["name"]))
        s.plugins[kind] = check_options(factory, opts, kind, label=f"{kind} {node['name']!r}")
        s.choices[kind] = PluginChoice(kind, str(node["name"]), s.plugins[kind])
    return s


def config_seed(cfg: Mapping[str, Any]) -> int:
    """``cfg.seed`` (default 0) as an integer >= 0, else a ConfigError."""
    try:
        seed = int(cfg.get("seed", 0))
    except (TypeError, ValueError):
        raise ConfigError(f"seed must be an integer, got {cfg.get('seed')!r}") from None
    if seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed}")
    return seed


def settings_of(cfg: Settings | Mapping[str, Any]) -> Settings:
    """``cfg`` if it is a :class:`~tkc.settings.Settings`, else the plain config checked once
    (:func:`tkc.settings.validate`; the seed first, worded as :func:`config_seed` words it)."""
    if isinstance(cfg, Settings):
        return cfg
    c = _plain(cfg)
    config_seed(c)
    return validate(c)
