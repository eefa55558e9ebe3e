"""The typed config schema: one dataclass per top-level config node, and plugin options read
from each plugin's constructor signature; validated by pydantic (:mod:`tkc.validation`).

Defaults and ranges live in one place: the dataclass below (core nodes, ``opt(0.25, "...", gt=0)``)
or the plugin's constructor (``Annotated[int, Range(ge=1, le=64)]``). :mod:`tkc.config` generates
from them the ConfigStore nodes ``tkc_defaults/...`` that the YAML files in ``conf/`` list in their
defaults lists; :mod:`tkc.validation` derives from them one pydantic model per node. A job's
composed config is checked once (:func:`validate`, called by ``tkc.cli.start_job``): one pydantic
pass over one model of the whole config, whose first error is one sentence naming the key, the
value, what is allowed and the override or file it came from::

    tkc run loop.tau_mm=-1        ->  tkc: error: loop.tau_mm must be > 0, got -1 (from the override loop.tau_mm=-1)
    tkc run descriptor.stride=1000 -> tkc: error: descriptor.stride must be in [1, 64], got 1000 (from ...)

:func:`validate` returns a :class:`Settings`: the typed objects code below the CLI reads
(``settings.loop``, ``.task``, ``.eval``, ``.pipeline``, ``.confidence``, ``.plugin(kind)``,
``.calibration``, ``.seed``); ``tkc.loop.run``, ``tkc.pipeline.build_pipeline``,
``tkc.eval.evaluate.evaluate`` and the ``tkc.app`` helpers take it (a plain config given to them
is checked once, on entry), and plugins are built from the checked options without a second check.

Adding an option to a core node is one line in its dataclass (``opt(...)``); to a plugin, one
constructor parameter. Another node is added in two lines::

    from tkc.settings import register_node
    register_node("pipeline", PipelineSettings)   # validated as cfg.pipeline (and task.pipeline hints)

(a module doing so at import is listed in :data:`SCHEMA_MODULES`, so the job prologue sees it).
"""
from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Callable, Literal, Mapping, Optional

import pydantic
from pydantic import AfterValidator, BeforeValidator, Field, ValidationError

from tkc import registry
from tkc.errors import ConfigError
from tkc.registry import PluginChoice
from tkc.validation import (NAME_OPTION, Node, Range, _as_mapping, _to_dataclass, check_options, check_value,
                            checked, config_error, describe_type, format_options, node_model, node_options, opt,
                            plugin_kwargs, plugin_model, plugin_options, pyd_type, show_value, validate_node, _split)

__all__ = [
    "Range", "opt", "LoopConfig", "SafetyConfig", "LoopSettings", "TaskConfig", "EvalConfig", "RecordConfig",
    "NODE_SCHEMAS", "register_node", "validate", "validate_node", "check_options", "plugin_options",
    "checked", "Settings", "PluginChoice", "NAME_OPTION", "check_value", "describe_type", "show_value",
    "format_options", "node_options",
    "PipelineSettings", "ConfidenceSettings", "settings_of",
]

#: seeds numpy's legacy global generator accepts (np.random.seed); torch and random take any of these
SEED_RANGE = Range(ge=0, lt=2**32)

# ----------------------------------------------------------------------------------------------
# the core nodes


@dataclass(frozen=True)
class LoopConfig:
    """Config node ``loop``: when Algorithm 1 stops."""

    tau_mm: float = opt(0.25, "stop when |dP| < tau_mm ...", gt=0)
    tau_deg: float = opt(1.0, "... and |theta| < tau_deg", gt=0)
    max_iters: int = opt(6, "most captures per run", ge=1, le=10000)
    success_mm: float = opt(0.5, "simulation only: converged and true error below this = success", gt=0)
    success_deg: Optional[float] = opt(None, "simulation only: ... and true rotation error below this, deg (null: 2 x tau_deg; not required where the run reports theta free)", gt=0)
    fresh_background: bool = opt(True, "capture a no-contact frame with the gripper open before each grasp and take that grasp's contact against it (the demonstration's background frame, its noise and drift, is then not common to every difference image); the demonstration's is used where that frame shows contact")
    contact_stats: bool = opt(True, "reconstruct every frame's gel surface (tkc.shape) and record its press depth, contact area and tilt; needs a gel calibration: sensor.calibration_file, or the simulator's own (docs/shape.md)")
    max_depth_change_mm: Optional[float] = opt(1.0, "refuse a grasp whose press depth differs from the demonstration's by more, mm (null: not checked; needs contact_stats)", gt=0)
    max_tilt_change_deg: Optional[float] = opt(5.0, "refuse a grasp whose contact tilt (about x or z) differs from the demonstration's by more, deg (null: not checked; needs contact_stats)", gt=0)


@dataclass(frozen=True)
class SafetyConfig:
    """Config node ``safety``: motion bounds checked before anything moves."""

    max_step_mm: float = opt(8.0, "largest single commanded shift, mm", gt=0)
    max_step_deg: float = opt(15.0, "largest single commanded rotation, deg", gt=0)
    max_total_mm: float = opt(12.0, "largest accumulated shift from the first grasp, mm", gt=0)
    max_total_deg: float = opt(25.0, "largest accumulated rotation from the first grasp, deg", gt=0)


@dataclass(frozen=True)
class LoopSettings(SafetyConfig, LoopConfig):
    """What the closed loop reads: the ``loop`` and ``safety`` nodes together (one object).

    Attributes:
        tau_mm, tau_deg: stop when |dP| < tau_mm and |theta| < tau_deg.
        max_iters: most captures per run.
        success_mm: in simulation, a converged run is a success if the true error is below this.
        success_deg: ... and its true rotation error below this (None: ``2 * tau_deg``); a run that
            converged with theta free (a rotationally symmetric contact) is judged in x, z only.
        fresh_background: a no-contact frame before each grasp is that grasp's background.
        contact_stats: record each grasp's press depth, contact area and tilt (tkc.shape.contact_stats).
        max_depth_change_mm, max_tilt_change_deg: a grasp whose press depth or tilt differs from the
            demonstration's by more is refused (the re-grasp did not reproduce the grasp).
        max_step_mm, max_step_deg: largest single commanded shift.
        max_total_mm, max_total_deg: largest accumulated shift from the first grasp.
    """

    @staticmethod
    def from_config(loop: Any = None, safety: Any = None) -> "LoopSettings":
        lp = validate_node(LoopConfig, _plain(loop), "loop")
        sf = validate_node(SafetyConfig, _plain(safety), "safety")
        return LoopSettings(**dataclasses.asdict(lp), **dataclasses.asdict(sf))


Pixel = tuple[float, float]


@dataclass(frozen=True)
class TaskConfig:
    """Config node ``task`` (conf/task/NAME.yaml)."""

    name: str = opt("", "the task's name (run folders, tables)")
    demo: Optional[str] = opt(None, "a demonstration folder; null = record one in the simulator")
    keypoints_uv: Optional[list[Pixel]] = opt(None, "goal keypoints (u, v) px for a simulated demonstration")
    demo_keypoints_uv: Optional[list[Pixel]] = opt(None, "replace the loaded demonstration's keypoints")
    object: Optional[dict[str, Any]] = opt(None, "simulator geometry: kind + parameters (checked against the simulator's object schema)")
    pipeline: Optional[dict[str, Any]] = opt(None, "estimation hints overriding the pipeline node")


@dataclass(frozen=True)
class EvalConfig:
    """Config node ``eval`` (conf/eval.yaml, ``tkc eval``)."""

    gross_mm: float = opt(2.0, "an error above this (mm) is a gross failure", gt=0)
    figures: int = opt(4, "trials drawn as match + heatmap pictures", ge=0)
    cache_dir: Optional[str] = opt(".tkc-cache", "matches cache shared by jobs (null = off)")
    batch_size: int = opt(8, "images per descriptor call", ge=1)
    progress: Literal["auto", "true", "false", True, False] = opt("auto", "tqdm bar: auto | true | false")
    keypoints_uv: Optional[list[Pixel]] = opt(None, "override the demonstration's keypoints")


@dataclass(frozen=True)
class RecordConfig:
    """Config node ``record``: extra records of a run (``tkc run``, ``tkc eval``) beyond its folder."""

    bag: Optional[str] = opt(None, "write the run as a ROS 2 bag: PATH.mcap (one MCAP file) or a rosbag2 folder; pip install '.[ros]', docs/ros.md")


#: node name -> dataclass; :func:`validate` checks ``cfg[name]`` against it when present
NODE_SCHEMAS: dict[str, type] = {
    "loop": LoopConfig,
    "safety": SafetyConfig,
    "task": TaskConfig,
    "eval": EvalConfig,
    "record": RecordConfig,
}

#: modules that register their nodes' schemas on import (imported by :func:`validate`)
SCHEMA_MODULES: list[str] = []

#: the pass's alias of the sensor's geometry keys (``sensor.profile``, ``sensor.calibration``)
GEOMETRY = "sensor geometry"

#: task keys that override a node (``task.pipeline`` overrides ``pipeline``): checked partially
#: against that node's schema once one is registered
TASK_HINTS = ("pipeline", "confidence")


def register_node(name: str, schema: type) -> None:
    """Validate config node ``name`` (and ``task.<name>`` hints, if any) with ``schema``."""
    if not dataclasses.is_dataclass(schema):
        raise TypeError(f"the schema of node {name!r} must be a dataclass, got {schema!r}")
    NODE_SCHEMAS[name] = schema


@dataclass
class PipelineSettings:
    """Config node ``pipeline`` (one default for every object; a task may still override keys in
    its optional ``pipeline:`` node)."""

    subtract_background: bool = opt(True, "describe 128 + gain * (image - background) when the demo has one")
    background_gain: float = opt(2.0, "contrast of that difference image", gt=0)
    extra_keypoints: int = opt(8, "also match up to this many distinctive goal points on the contact", ge=0)
    extra_min_separation_px: float = opt(24.0, "spacing of the proposed points, px", gt=0)
    extra_min_ratio: float = opt(0.0, "each at least this fraction as distinctive as the least distinctive demo keypoint", ge=0)
    contact: bool = opt(True, "whole-contact registration, refinement and verification of every estimate")
    refine: bool = opt(True, "sub-pixel ECC refinement of the contact hypotheses (kept only where the score improves)")
    max_rotation_deg: float = opt(10.0, "rotation prior of the contact search, deg", gt=0, le=45)
    theta_step_deg: float = opt(2.0, "angle grid of the contact search, deg (>= 0.1: a finer grid only costs time)", ge=0.1, le=10)
    max_shift_mm: float = opt(9.0, "largest translation the contact search considers, mm (the GelSight Mini's field is 15 x 20 mm)", gt=0, le=25)
    candidates: int = opt(8, "separated optima of the search that are refined", ge=1, le=64)
    ambiguity_margin: float = opt(0.05, "a rival within margin * the score's drop 1 mm away (its sharpness), on shared pixels, makes the estimate ambiguous", ge=0, le=1)
    min_ncc: float = opt(0.4, "verification: least correlation of the aligned contact images", ge=-1, le=1)
    min_coverage: float = opt(0.15, "verification: least fraction of the goal's contact in view", ge=0, le=1)
    chance_margin: float = opt(0.1, "verification: the correlation floor is at least the goal's chance level (phase-randomised surrogates of its contact) + this; >= 1 skips the measurement", ge=0)
    partial_views: bool = opt(True, "most of the goal's contact out of view but the view matches: a damped step (never converged) instead of a refusal")
    min_partial_coverage: float = opt(0.05, "below min_coverage but at least this in view, a matching contact gives a damped partial step (never converged)", ge=0, le=1)
    cautious_steps: bool = opt(True, "ambiguous between separate poses only (a period, a near-repeat): a damped step toward the least-motion explanation (never converged); false: only along the constrained directions")
    repeats: bool = opt(True, "where the goal's contact repeats itself (a lattice, parallel ridges), the best pose moved by a repeat is a rival: ambiguous when it verifies, whatever the score gap")
    precision_mm: float = opt(0.08, "a direction whose 1-sigma precision is worse than this is unconstrained, mm", gt=0)


@dataclass
class ConfidenceSettings:
    """Config node ``confidence``: how keypoint pairs are filtered."""

    min_score: float = opt(0.0, "pairs scoring below this are dropped (the step is refused only when too few remain)")
    max_residual_mm: float = opt(1.0, "a keypoint fit with a larger RMS residual is not used, mm", gt=0)
    partial_steps: bool = opt(True, "without the contact stage: too few pairs but >= 1 -> a translation-only step")


register_node("pipeline", PipelineSettings)
register_node("confidence", ConfidenceSettings)


# ----------------------------------------------------------------------------------------------
# the whole config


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
        viz: the ``viz`` node (the observers it selects and their options).
        observers: observer name -> its options, checked in the one pass (as a plugin's).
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
    observers: dict[str, dict[str, Any]] = field(default_factory=dict)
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


def _plain(cfg: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(cfg, (DictConfig, ListConfig)):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return cfg


def _no_name(kind: str) -> ConfigError:
    return ConfigError(f"the {kind} config has no 'name'; set {kind}=NAME (one of: {', '.join(registry.names(kind))})")


def _partial(schema: type) -> Any:
    """A node's pydantic type that keeps only the keys given (task hints over a node)."""
    return Annotated[node_model(schema), BeforeValidator(_as_mapping(schema)), AfterValidator(_to_dataclass(schema, True))]


def _plugin_type(model: type[pydantic.BaseModel] | None) -> Any:
    return Any if model is None else Annotated[model, AfterValidator(plugin_kwargs)]


def validate(cfg: Settings | Mapping[str, Any], source: Callable[[str], str | None] | None = None) -> Settings:
    """Check a composed config (``tkc run`` / ``tkc eval``) and return its typed objects.

    One pydantic model of the whole config is validated once: ``seed``, every node in
    :data:`NODE_SCHEMAS` that the config has, ``task.<node>`` hints (against the node's model, only
    the keys given) and the options of every selected plugin (its constructor's model). The sensor's
    ``profile`` and ``calibration`` are checked in the same pass and merged there: the calibration is
    the profile's with the configured keys over it (:func:`tkc.profiles.geometry_schema`).
    A :class:`Settings` is returned as it is (it was checked when it was made).

    Args:
        source: dotted key -> where its value came from (``"the override loop.tau_mm=-1"``, a file),
            appended to the error sentence (``tkc.provenance``); None: not named.
    Raises:
        ConfigError: one sentence naming the first bad key, its value and what it allows.
    """
    if isinstance(cfg, Settings):
        return cfg
    for m in SCHEMA_MODULES:
        importlib.import_module(m)
    c = _plain(cfg)
    if not isinstance(c, AbcMapping):
        raise ConfigError(f"the config must be a mapping of nodes (loop, task, descriptor, ...), got {c!r}")
    fields: dict[str, Any] = {}
    data: dict[str, Any] = {}
    names: dict[str, Node] = {}

    def add(alias: str, typ: Any, value: Any, node: Node) -> None:
        fields[f"f{len(fields)}"] = (typ, Field(alias=alias))
        data[alias] = value
        names[alias] = node

    if "seed" in c:
        add("seed", pyd_type(int, SEED_RANGE), c["seed"], Node("seed", "seed", None, Annotated[int, SEED_RANGE]))
    for name, schema in NODE_SCHEMAS.items():
        if name in c:
            add(name, pyd_type(schema), c[name] if c[name] is not None else {},
                Node(name, name, node_model(schema), schema))
    task = c.get("task") if isinstance(c.get("task"), AbcMapping) else {}
    for name in TASK_HINTS:  # the task's hints over a node, named as such (task.pipeline.x)
        hints = task.get(name) if name in NODE_SCHEMAS else None
        if hints:
            add(f"task.{name}", _partial(NODE_SCHEMAS[name]), hints, Node(f"task.{name}", f"task.{name}",
                                                                              node_model(NODE_SCHEMAS[name])))
    task_nodes: dict[str, Callable[[Mapping[str, Any]], tuple[type, Mapping[str, Any]]]] = {}
    for kind in registry.KINDS:
        node = c.get(kind)
        if node is None:
            continue
        if not isinstance(node, AbcMapping) or "name" not in node:
            raise _no_name(kind)
        opts = {k: v for k, v in node.items() if k != "name"}
        name = str(node["name"])
        if kind == "sensor":  # sensor.profile and sensor.calibration: the calibration, not options
            # import-inside: torch (tkc.profiles -> tkc.geometry -> tkc.types) loads only where a sensor is configured
            from tkc import profiles  # sensor.profile: the calibration's defaults

            opts.pop("profile", None), opts.pop("calibration", None)
            typ, label = profiles.geometry_schema(name, profiles.declared_profile(name))
            add(GEOMETRY, typ, profiles.geometry_keys(node), label)  # checked and merged over the profile
        factory = registry.load(kind, name)
        model = plugin_model(factory).model
        add(kind, _plugin_type(model), opts, Node(kind, f"{kind} {name!r}", model))
        for key, schema_of in (getattr(factory, "task_nodes", None) or {}).items():
            task_nodes.setdefault(key, schema_of)  # a node of the task this plugin reads (the simulator: object)
    for key, schema_of in task_nodes.items():
        if isinstance(task.get(key), AbcMapping):
            try:
                schema, params = schema_of(task[key])
            except ConfigError as e:  # an unknown kind: named with where it came from
                raise _sourced(e, f"task.{key}.kind", source) from None
            add(f"task.{key}", node_model(schema), params, Node(f"task.{key}", f"task.{key}", node_model(schema), schema))
    viz = c.get("viz") if isinstance(c.get("viz"), AbcMapping) else {}
    for name in registry.observer_names(viz):  # each observer's options, as a plugin's (viz.<name>)
        factory = registry.load_observer(name)
        sig = plugin_model(factory)
        options = registry.observer_options(name, factory, viz)
        own = viz.get(name) if isinstance(viz.get(name), AbcMapping) else {}
        for k in sorted(options.keys() - own.keys()):  # a shared key (viz.save): named as it is set
            if f"viz.{k}" not in data and k in sig.hints:
                add(f"viz.{k}", pyd_type(*_split(sig.hints[k])), options[k], Node(f"viz.{k}", f"viz.{k}", None, sig.hints[k]))
        add(f"viz.{name}", _plugin_type(sig.model), options, Node(f"viz.{name}", f"observer {name!r}", sig.model))
    root = pydantic.create_model("TkcConfig", __config__=pydantic.ConfigDict(extra="ignore", arbitrary_types_allowed=True),
                                 **fields)
    try:
        m = root.model_validate(data)
    except ValidationError as e:
        raise config_error(e, names.__getitem__, source) from None
    got = {alias: getattr(m, f) for f, alias in zip(fields, data)}
    s = Settings(seed=got.get("seed", 0))
    s.nodes = {n: got[n] for n in NODE_SCHEMAS if n in got}
    for name in TASK_HINTS:
        if name not in NODE_SCHEMAS:
            continue
        schema = NODE_SCHEMAS[name]
        base = s.nodes.get(name)
        kw = {f.name: getattr(base, f.name) for f in dataclasses.fields(schema) if f.init} if base is not None else {}
        try:  # the node as the pipeline reads it: checked values, the dataclass's own cross-field checks
            s.effective[name] = schema(**{**kw, **got.get(f"task.{name}", {})})
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{name}: {e}") from None
    s.viz = dict(viz)
    s.observers = {n: dict(got[f"viz.{n}"]) for n in registry.observer_names(viz)}
    s.dataset = c.get("dataset")
    s.loop = LoopSettings(**dataclasses.asdict(s.nodes.get("loop", LoopConfig())),
                          **dataclasses.asdict(s.nodes.get("safety", SafetyConfig())))
    s.calibration = got.get(GEOMETRY)
    for kind in registry.KINDS:
        if kind in got:
            s.plugins[kind] = dict(got[kind])
            s.choices[kind] = PluginChoice(kind, str(c[kind]["name"]), s.plugins[kind])
    return s


def _sourced(e: ConfigError, key: str | None, source: Callable[[str], str | None] | None) -> ConfigError:
    """``e`` with where ``key``'s value came from appended, as the pass words it (``(from ...)``)."""
    try:
        where = source(key) if source and key else None
    except Exception:  # noqa: BLE001 - a courtesy, never a second failure
        where = None
    return ConfigError(f"{e} (from {where})") if where else e


def settings_of(cfg: Settings | Mapping[str, Any]) -> Settings:
    """``cfg`` if it is a :class:`Settings`, else the plain config checked once (:func:`validate`)."""
    return cfg if isinstance(cfg, Settings) else validate(cfg)
