"""The typed config schema: one dataclass per top-level config node, and plugin options read
from each plugin's constructor signature.

Defaults live in one place: the dataclass below (core nodes) or the plugin's constructor (plugin
options). :mod:`tkc.config` generates from them the ConfigStore nodes ``tkc_defaults/...`` that the
YAML files in ``conf/`` list in their defaults lists; the YAML files only select and override
(``tests/tkc/test_settings.py`` fails on a YAML key that restates its Python default). Types and ranges are
checked when a job's config is composed (:func:`validate`, called by ``tkc.cli.start_job``), with
one sentence naming the key and the allowed range::

    tkc run loop.tau_mm=-1        ->  tkc: error: loop.tau_mm must be > 0, got -1
    tkc run descriptor.stride=1000 -> tkc: error: descriptor.stride must be in [1, 64], got 1000

:func:`validate` returns a :class:`Settings`: the typed objects code below the CLI reads
(``settings.loop``, ``.task``, ``.eval``, ``.pipeline``, ``.confidence``, ``.plugin(kind)``,
``.calibration``, ``.seed``); ``tkc.loop.run``, ``tkc.pipeline.build_pipeline``,
``tkc.eval.evaluate.evaluate`` and the ``tkc.app`` helpers take it (a plain config given to them
is checked once, on entry).

Ranges are declared next to the default: ``opt(0.25, gt=0)`` in a dataclass, or
``Annotated[int, Range(ge=1, le=64)]`` in a constructor signature. A third-party plugin needs
nothing from this module: its constructor's type hints are checked as they are (unknown option ->
the known ones are listed; wrong type -> one sentence), and it may use :class:`Range` too.

Nodes are registered in :data:`NODE_SCHEMAS` (node name -> dataclass); another node is added in two
lines::

    from tkc.settings import register_node
    register_node("pipeline", PipelineSettings)   # validated as cfg.pipeline (and task.pipeline hints)

(a module doing so at import is listed in :data:`SCHEMA_MODULES`, so the job prologue sees it).
"""
from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import types
import typing
from collections.abc import Mapping as AbcMapping, Sequence as AbcSequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Mapping, Optional, Union

from tkc.errors import ConfigError

if typing.TYPE_CHECKING:  # registered by tkc.pipeline (which imports this module)
    from tkc.pipeline import ConfidenceSettings, PipelineSettings

__all__ = [
    "Range", "opt", "LoopConfig", "SafetyConfig", "LoopSettings", "TaskConfig", "EvalConfig", "RecordConfig",
    "NODE_SCHEMAS", "register_node", "validate", "validate_node", "check_options", "plugin_options",
    "checked", "Settings", "PluginChoice",
]


# ----------------------------------------------------------------------------------------------
# ranges and value checks


@dataclass(frozen=True)
class Range:
    """Allowed numeric range of a value (``gt``/``ge``/``lt``/``le``, each optional). A float must
    also be finite (NaN and infinity are refused, with or without a range) unless ``allow_inf``."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    allow_inf: bool = False

    def describe(self) -> str:
        lo = f"({_num(self.gt)}" if self.gt is not None else (f"[{_num(self.ge)}" if self.ge is not None else None)
        hi = f"{_num(self.lt)})" if self.lt is not None else (f"{_num(self.le)}]" if self.le is not None else None)
        if lo and hi:
            return f"in {lo}, {hi}"
        if lo:
            return f"> {_num(self.gt)}" if self.gt is not None else f">= {_num(self.ge)}"
        if hi:
            return f"< {_num(self.lt)}" if self.lt is not None else f"<= {_num(self.le)}"
        return "any number"

    def ok(self, x: float) -> bool:
        return not ((self.gt is not None and not x > self.gt) or (self.ge is not None and not x >= self.ge)
                    or (self.lt is not None and not x < self.lt) or (self.le is not None and not x <= self.le))


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


def opt(default: Any = dataclasses.MISSING, doc: str = "", *, default_factory: Any = dataclasses.MISSING,
        gt: float | None = None, ge: float | None = None, lt: float | None = None, le: float | None = None,
        allow_inf: bool = False) -> Any:
    """A dataclass field with a default, an optional range and a one-line description (a float is
    finite unless ``allow_inf``)."""
    meta: dict[str, Any] = {"doc": doc}
    if any(b is not None for b in (gt, ge, lt, le)) or allow_inf:
        meta["range"] = Range(gt=gt, ge=ge, lt=lt, le=le, allow_inf=allow_inf)
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


_NONE = type(None)


def _split(hint: Any) -> tuple[Any, Range | None]:
    """``Annotated[T, Range(..)]`` -> ``(T, Range)``."""
    if typing.get_origin(hint) is Annotated:
        base, *extra = typing.get_args(hint)
        rng = next((e for e in extra if isinstance(e, Range)), None)
        return base, rng
    return hint, None


def _range_of(hint: Any) -> Range | None:
    """The range of a hint, also inside ``Optional[Annotated[...]]`` (for listings)."""
    base, rng = _split(hint)
    if rng is None and typing.get_origin(base) in (Union, types.UnionType):
        rng = next((r for r in (_split(a)[1] for a in typing.get_args(base)) if r is not None), None)
    return rng


def show_value(v: Any) -> str:
    """A value as it would be written in a YAML override (``null``, ``[0.45, 0.55]``, ``{x_mm: 5.0}``)."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        v = dataclasses.asdict(v)
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k}: {show_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(show_value(x) for x in v) + "]"
    if isinstance(v, str):
        return v if v and " " not in v else repr(v)
    return _show(v)


def describe_type(hint: Any) -> str:
    """A short human name of a type hint ("a number", "an integer or null", ...)."""
    hint, rng = _split(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any or hint is inspect.Parameter.empty:
        return "anything"
    if origin in (Union, types.UnionType):
        parts = [describe_type(a) for a in args if a is not _NONE]
        s = " or ".join(parts)
        return s + " or null" if _NONE in args else s
    if origin is Literal:
        return "one of " + ", ".join(dict.fromkeys(_lit(a) for a in args))
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an integer" + (f" {rng.describe()}" if rng else "")
    if hint is float:
        return "a number" + (f" {rng.describe()}" if rng else "")
    if hint is str or hint is Path:
        return "a string"
    if dataclasses.is_dataclass(hint):
        return "a mapping {" + ", ".join(f.name for f in dataclasses.fields(hint)) + "}"
    if origin is tuple and args and args[-1] is not Ellipsis:
        return f"a list of {len(args)} values"
    if origin in (list, tuple, AbcSequence) or hint in (list, tuple):
        return "a list"
    if origin in (dict, AbcMapping) or hint in (dict, AbcMapping, Mapping):
        return "a mapping"
    return getattr(hint, "__name__", str(hint))


def _lit(a: Any) -> str:
    return "null" if a is None else ("true" if a is True else ("false" if a is False else str(a)))


class _Mismatch(Exception):
    """The value does not have the hinted type (the caller words the message)."""


def check_value(key: str, value: Any, hint: Any, rng: Range | None = None) -> Any:
    """``value`` checked against a type hint and range; returns it converted (list -> tuple for
    tuple hints, a mapping -> the dataclass for dataclass hints, int -> float for float hints).

    Raises:
        ConfigError: one sentence naming ``key``, what is allowed, and the value given.
    """
    base, rng2 = _split(hint)
    rng = rng or rng2
    try:
        out = _check(key, value, base)
    except _Mismatch:
        allowed = describe_type(base)
        if rng and base in (int, float):
            allowed += f" {rng.describe()}"
        raise ConfigError(f"{key} must be {allowed}, got {_show(value)}") from None
    _check_finite(key, out, value, rng)
    if rng is not None and isinstance(out, (int, float)) and not isinstance(out, bool) and not rng.ok(out):
        raise ConfigError(f"{key} must be {rng.describe()}, got {_show(value)}")
    return out


def _check_finite(key: str, out: Any, value: Any, rng: Range | None) -> None:
    """A float value must be finite (NaN and infinity pass no bound meaningfully) unless its range
    says ``allow_inf`` (then NaN is still refused)."""
    if not isinstance(out, float) or math.isfinite(out) or (rng is not None and rng.allow_inf and not math.isnan(out)):
        return
    within = f" {rng.describe()}" if rng is not None and rng.describe() != "any number" else ""
    raise ConfigError(f"{key} must be a finite number{within}, got {_show(value)}")


def _show(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return repr(v)
    return str(v)


def _check(key: str, value: Any, hint: Any) -> Any:
    if hint is Any or hint is inspect.Parameter.empty or hint is object:
        return value
    if isinstance(hint, str):  # an unresolvable forward reference: nothing to check
        return value
    hint, rng = _split(hint)
    if rng is not None:  # a type mismatch propagates (a union tries its next member); a range error is final
        out = _check(key, value, hint)
        if isinstance(out, (int, float)) and not isinstance(out, bool) and not rng.ok(out):
            raise ConfigError(f"{key} must be {rng.describe()}, got {_show(value)}")
        return out
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        if value is None:
            if _NONE in args:
                return None
            raise _Mismatch
        for a in args:
            if a is _NONE:
                continue
            try:
                return _check(key, value, a)
            except _Mismatch:
                continue
        raise _Mismatch
    if origin is Literal:
        for a in args:
            if value == a and type(value) is type(a):
                return value
        raise _Mismatch
    if hint is _NONE:
        if value is None:
            return None
        raise _Mismatch
    if value is None:
        raise _Mismatch
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise _Mismatch
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer() and abs(value) <= 2**53:  # 1e308 is no count
            return int(value)
        raise _Mismatch
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise _Mismatch
    if hint is str:
        if isinstance(value, str):
            return value
        raise _Mismatch
    if hint is Path:
        if isinstance(value, (str, Path)):
            return Path(value)
        raise _Mismatch
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if isinstance(value, hint):
            return value
        if isinstance(value, AbcMapping):
            return validate_node(hint, value, key)
        raise _Mismatch
    if origin is tuple or hint is tuple:
        if not isinstance(value, (list, tuple)):
            raise _Mismatch
        if args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise _Mismatch
            return tuple(check_value(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
        a = args[0] if args else Any
        return tuple(check_value(f"{key}[{i}]", v, a) for i, v in enumerate(value))
    if origin in (list, AbcSequence) or hint in (list, AbcSequence, typing.Sequence):
        if not isinstance(value, (list, tuple)):
            raise _Mismatch
        a = args[0] if args else Any
        return [check_value(f"{key}[{i}]", v, a) for i, v in enumerate(value)]
    if origin in (dict, AbcMapping) or hint in (dict, AbcMapping, Mapping, typing.Dict):
        if not isinstance(value, AbcMapping):
            raise _Mismatch
        if len(args) == 2:
            return {k: check_value(f"{key}.{k}", v, args[1]) for k, v in value.items()}
        return value
    if isinstance(hint, type):
        if isinstance(value, hint):
            return value
        raise _Mismatch
    return value


#: seeds numpy's legacy global generator accepts (np.random.seed); torch and random take any of these
SEED_RANGE = Range(ge=0, lt=2**32)


# ----------------------------------------------------------------------------------------------
# dataclass nodes


def _hints(obj: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(obj, include_extras=True)
    except Exception:  # an unresolvable annotation: check what can be checked
        return {k: (v if not isinstance(v, str) else Any) for k, v in getattr(obj, "__annotations__", {}).items()}


def validate_node(schema: type, data: Mapping[str, Any] | None, prefix: str, partial: bool = False) -> Any:
    """Check a config mapping against a dataclass; returns the dataclass instance (or, with
    ``partial``, a dict of the given keys only, checked: for override nodes such as task hints).

    Raises:
        ConfigError: an unknown key (the known ones are listed) or a wrong value (key and range).
    """
    if data is None:
        return {} if partial else schema()
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        data = dataclasses.asdict(data)
    if not isinstance(data, AbcMapping):
        raise ConfigError(f"{prefix} must be a mapping {{{', '.join(f.name for f in dataclasses.fields(schema))}}}, "
                          f"got {_show(data)}")
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        raise ConfigError(f"{prefix} has no option {', '.join(repr(str(k)) for k in unknown)}; "
                          f"its options are: {', '.join(fields)}")
    hints = _hints(schema)
    kw = {k: check_value(f"{prefix}.{k}", v, hints.get(k, Any), fields[k].metadata.get("range"))
          for k, v in data.items()}
    if partial:
        return kw
    try:
        return schema(**kw)
    except ConfigError:
        raise
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{prefix}: {e}") from None


def node_options(schema: type) -> dict[str, dict[str, Any]]:
    """``{key: {default, type, range, doc}}`` of a dataclass node (for listings)."""
    hints = _hints(schema)
    out = {}
    for f in dataclasses.fields(schema):
        if f.default is not dataclasses.MISSING:
            d = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            d = f.default_factory()  # type: ignore[misc]
        else:
            d = dataclasses.MISSING
        base, rng = _split(hints.get(f.name, Any))
        rng = f.metadata.get("range") or rng
        out[f.name] = {"default": d, "type": describe_type(base), "range": rng.describe() if rng else "",
                       "doc": f.metadata.get("doc", "")}
    return out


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
    object: Optional[dict[str, Any]] = opt(None, "simulator geometry: kind + parameters (checked by the simulator)")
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
SCHEMA_MODULES: list[str] = ["tkc.pipeline"]

#: task keys that override a node (``task.pipeline`` overrides ``pipeline``): checked partially
#: against that node's schema once one is registered
TASK_HINTS = ("pipeline", "confidence")


def register_node(name: str, schema: type) -> None:
    """Validate config node ``name`` (and ``task.<name>`` hints, if any) with ``schema``."""
    if not dataclasses.is_dataclass(schema):
        raise TypeError(f"the schema of node {name!r} must be a dataclass, got {schema!r}")
    NODE_SCHEMAS[name] = schema


# ----------------------------------------------------------------------------------------------
# plugin options (from the constructor signature)


def _params(factory: Callable[..., Any]) -> tuple[dict[str, inspect.Parameter], bool, dict[str, Any]]:
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # no introspectable signature: nothing to check, anything goes
        return {}, True, {}
    params = {n: p for n, p in sig.parameters.items()
              if n not in ("self", "context") and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    target = factory.__init__ if isinstance(factory, type) else factory  # type: ignore[misc]
    return params, takes_kwargs, _hints(inspect.unwrap(target))


def plugin_options(factory: Callable[..., Any]) -> dict[str, dict[str, Any]]:
    """``{option: {default, type, range}}`` of a plugin from its constructor (``default`` is
    ``inspect.Parameter.empty`` for a required option)."""
    params, _, hints = _params(factory)
    out = {}
    for n, p in params.items():
        hint = hints.get(n, p.annotation if not isinstance(p.annotation, str) else Any)
        rng = _range_of(hint)
        out[_disp(n)] = {"default": p.default, "type": describe_type(_split(hint)[0]), "range": rng.describe() if rng else ""}
    return out


def format_options(factory: Callable[..., Any]) -> str:
    """``bin_size=6 stride=4 (in [1, 64]) ...``: a plugin's options with defaults, one line."""
    parts = []
    for n, o in plugin_options(factory).items():
        d = "(required)" if o["default"] is inspect.Parameter.empty else show_value(o["default"])
        parts.append(f"{n}={d}" + (f" ({o['range']})" if o["range"] else ""))
    return " ".join(parts) or "(no options)"


def check_options(factory: Callable[..., Any], options: Mapping[str, Any], prefix: str,
                  label: str | None = None) -> dict[str, Any]:
    """A plugin's config options checked against its constructor signature; returns them converted.

    Raises:
        ConfigError: unknown option (the known ones listed), missing required option, wrong type
            or a value outside a declared :class:`Range`.
    """
    params, takes_kwargs, hints = _params(factory)
    label = label or prefix
    options = dict(options)
    if NAME_OPTION in options and "name" in params and NAME_OPTION not in params:
        options["name"] = options.pop(NAME_OPTION)  # the plugin's own `name` option (`name` selects the plugin)
    unknown = [k for k in options if k not in params]
    if unknown and not takes_kwargs:
        raise ConfigError(f"{label} has no option {', '.join(repr(_disp(k)) for k in unknown)}; its options are: "
                          f"{', '.join(map(_disp, params)) or 'none'}")
    out = dict(options)
    for n, p in params.items():
        v = options.get(n, p.default)
        if v is inspect.Parameter.empty or (isinstance(v, str) and v == "???"):
            raise ConfigError(f"{prefix}.{_disp(n)} is required by {label}; set {prefix}.{_disp(n)}=...")
        if n in options:
            hint = hints.get(n, p.annotation)
            out[n] = check_value(f"{prefix}.{_disp(n)}", v, hint)
    return out


#: the config key of a plugin's own ``name`` parameter (``name`` selects the plugin; tkc.registry)
NAME_OPTION = "name_"


def _disp(n: str) -> str:
    return NAME_OPTION if n == "name" else str(n)


def checked(prefix: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorate a plugin's ``__init__``: its keyword arguments are checked against the signature's
    type hints and :class:`Range` annotations (the same check as at config composition), so the
    Python API and the CLI accept the same values::

        @checked("descriptor")
        def __init__(self, stride: Annotated[int, Range(ge=1, le=64)] = 4) -> None: ...
    """

    def deco(init: Callable[..., Any]) -> Callable[..., Any]:
        sig = inspect.signature(init)
        cache: dict[str, Any] = {}

        @functools.wraps(init)
        def wrapper(self: Any, *args: Any, **kwargs: Any) -> None:
            if "hints" not in cache:
                cache["hints"] = _hints(init)
            hints = cache["hints"]
            bound = sig.bind(self, *args, **kwargs)
            for n, v in list(bound.arguments.items()):
                if n in ("self", "context") or n not in hints:
                    continue
                bound.arguments[n] = check_value(f"{prefix}.{n}", v, hints[n])
            init(*bound.args, **bound.kwargs)

        return wrapper

    return deco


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
            from tkc import registry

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


def validate(cfg: Settings | Mapping[str, Any]) -> Settings:
    """Check a composed config (``tkc run`` / ``tkc eval``) and return its typed objects.

    Checks ``seed``, every node in :data:`NODE_SCHEMAS` that the config has (``task.<node>``
    hints against the node's schema, partially), the sensor ``calibration`` and every plugin
    group's options against the selected plugin's constructor.

    A :class:`Settings` is returned as it is (it was checked when it was made).

    Raises:
        ConfigError: one sentence naming the first bad key and what it allows.
    """
    import importlib

    from tkc import registry
    from tkc.geometry import SensorCalibration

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
            from tkc.profiles import sensor_geometry  # sensor.profile: the calibration's defaults

            s.calibration = sensor_geometry(node)  # a sensor that declares no geometry: one sentence
            opts.pop("profile", None), opts.pop("calibration", None)
        factory = registry.load(kind, str(node["name"]))
        s.plugins[kind] = check_options(factory, opts, kind, label=f"{kind} {node['name']!r}")
        s.choices[kind] = PluginChoice(kind, str(node["name"]), s.plugins[kind])
    return s
