"""Hydra config assembly: tkc's own conf/ plus the config options plugins contribute.

A third-party package contributes options in one of two ways, both without touching tkc:
  * a ``tkc.conf`` entry point naming a package whose folders are config groups
    (``descriptor/NAME.yaml`` ...): every YAML there becomes an option;
  * nothing at all: a registered plugin without a YAML gets as its option the node generated
    from its constructor (``name: NAME`` and every option at its default; see below).

A broken contribution never takes the others down: a conf package that fails to import (a
missing dependency, OpenCV's missing libGL ...), a YAML that does not parse, a YAML whose
``name:`` is not its file name (unless it is a preset of that plugin, :func:`is_preset`), or an option another distribution already provides is reported
as one line naming the distribution and the file (:func:`problems`; ``tkc`` prints them as
warnings) and skipped. tkc's own options win a clash; among plugins the distribution that wins
the entry-point clash (:func:`tkc.registry.dist_rank`) provides the option.

Defaults live in Python only. Before any compose, :func:`register_plugin_configs` stores in the
ConfigStore, under the group :data:`DEFAULTS_GROUP`, one node of defaults per

  * core node (``tkc_defaults/loop``, ``safety``, ``pipeline``, ``confidence``, ``eval``): from its
    dataclass in :data:`tkc.settings.NODE_SCHEMAS` (``task`` is a selection and has none);
  * registered plugin (``tkc_defaults/<kind>/<name>``, built-in and third-party): from its
    constructor signature (:func:`tkc.settings.plugin_options`; its own ``name`` as ``name_``, a
    required option as ``???``, a sensor's ``calibration`` from
    :class:`~tkc.geometry.SensorCalibration`);
  * registered observer (``tkc_defaults/viz/<name>``): from its constructor.

A YAML option then only selects and overrides::

    # conf/descriptor/sift.yaml
    defaults:
      - /tkc_defaults/descriptor/sift@_here_   # every option with its constructor default
      - _self_
    name: sift

and the composed config (``tkc run --cfg job``, the run folder's ``config.yaml``) still holds
every option with its value. Each node is generated as a dataclass whose fields are all
``typing.Any`` (:func:`defaults_schema`; tkc's own validator, :func:`tkc.settings.validate`,
checks types and ranges in one sentence) and stored untyped: a typed (structured) node would make
OmegaConf refuse, with its own message, any key its dataclass lacks (a misspelt option in a
user's YAML, a ``**kwargs`` plugin's extra options) before tkc could name the known options.
A plugin whose node cannot be generated (it fails to import, an unintrospectable signature) gets
an empty node, so a YAML listing it still composes and the plugin's own error is reported when it
is selected, as before; a default that no config can hold (an arbitrary object) is left out of
the node (the constructor still applies it).
"""
from __future__ import annotations

import copy
import dataclasses
import inspect
import re
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from tkc import registry

CONFIG_MODULE = "tkc.conf"
GROUPS = (*registry.KINDS, "task", "experiment")
#: ConfigStore group of the generated defaults nodes (not an option of any group users select)
DEFAULTS_GROUP = "tkc_defaults"
_registered = False
_problems: list[str] = []


def problems() -> list[str]:
    """One line per broken config contribution (a conf package that fails to import, a YAML that
    does not parse or names another plugin, an option already provided). Name clashes are
    warned where the name is used (:func:`tkc.registry.warn_clash`)."""
    register_plugin_configs()
    return list(_problems)


def _yaml_options(module: str, dist: str = "tkc", report: list[str] | None = None) -> Iterator[tuple[str, str, object]]:
    """(group, option, resource) for each ``<group>/<option>.yaml`` in a package."""
    try:
        root = resources.files(module)
    except Exception as e:  # the package (or its parent) fails to import: report, never fatal
        if report is not None:
            report.append(f"{dist}: its conf package {module!r} failed to import{registry.where(e)} "
                          f"({type(e).__name__}: {_first_line(e)}); its config options are unavailable")
        return
    for group in GROUPS:
        d = root / group
        if not d.is_dir():
            continue
        for f in d.iterdir():
            if f.name.endswith(".yaml"):
                yield group, f.name[: -len(".yaml")], f


def option_yamls(kind: str) -> dict[str, dict[str, Any]]:
    """``{option: its YAML as a mapping}`` of every YAML option of a plugin kind (tkc's own first,
    then the conf packages in clash-winning order: the file Hydra uses for that option)."""
    out: dict[str, dict[str, Any]] = {}
    for module in [CONFIG_MODULE] + [m for _, m in registry.config_packages()]:
        for g, name, res in _yaml_options(module):
            if g == kind and name not in out:
                try:
                    node = OmegaConf.to_container(OmegaConf.create(res.read_text()))
                except Exception:  # noqa: BLE001 - reported by problems()
                    continue
                if isinstance(node, dict):
                    out[name] = node
    return out


def option_values(kind: str, option: str, yamls: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The values ``tkc run {kind}={option}`` gives the plugin's options: its YAML's over the
    generated defaults of the plugin it selects (a preset's ``name:``), ``{}`` if unknown."""
    register_plugin_configs()
    node = dict((option_yamls(kind) if yamls is None else yamls).get(option) or {})
    plugin = str(node.get("name", option))
    values = dict(_generated.get((kind, plugin)) or {})
    values.update({k: v for k, v in node.items() if k != "defaults"})
    return values


def builtin_options() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {g: set() for g in GROUPS}
    for g, name, _ in _yaml_options(CONFIG_MODULE):
        out[g].add(name)
    return out


def _first_line(e: BaseException) -> str:
    return (str(e).strip().splitlines() or [type(e).__name__])[0].strip()


def is_preset(group: str, node: Any) -> bool:
    """A YAML option that is a preset of another plugin: its ``name:`` selects that plugin and its
    defaults list that plugin's generated node (``descriptor/dino_vits16.yaml``: ``name: dino``,
    ``/tkc_defaults/descriptor/dino@_here_``, ``model: vits16``)."""
    sel = node.get("name") if hasattr(node, "get") else None
    defaults = node.get("defaults") if hasattr(node, "get") else None
    return sel is not None and f"/{DEFAULTS_GROUP}/{group}/{sel}@_here_" in [str(d) for d in (defaults or [])]


def _name_mismatch(g: str, name: str, node: object, dist: str, res: object, report: list[str]) -> None:
    if g not in registry.KINDS or not hasattr(node, "get"):
        return
    sel = node.get("name")  # type: ignore[union-attr]
    if sel is not None and str(sel) != name and not is_preset(g, node):
        report.append(f"{dist}: {res}: 'name: {sel}' differs from the file name, so the option {g}={name} runs the "
                      f"plugin {sel!r}; rename the file or the name")


def register_plugin_configs() -> dict[str, dict[str, str]]:
    """Store contributed options in Hydra's ConfigStore; returns ``{group: {option: provider}}``."""
    global _registered
    report: list[str] = []
    builtin = registry.BUILTIN_DIST
    provided: dict[str, dict[str, str]] = {g: {} for g in GROUPS}
    for g, name, res in _yaml_options(CONFIG_MODULE, builtin, report):
        provided[g][name] = builtin
        if g in registry.KINDS and not _registered:
            try:
                _name_mismatch(g, name, OmegaConf.create(res.read_text()), builtin, res, report)
            except Exception:
                pass  # tkc's own YAML errors are Hydra's to report
    cs = ConfigStore.instance()
    lost = {(k, n, registry.normalize_dist(d)) for k in registry.KINDS
            for n, (_, others) in registry.clashes(registry.GROUP_PREFIX + k).items() for d in others}
    for dist, module in registry.config_packages():
        for g, name, res in _yaml_options(module, dist, report):
            if name in provided[g]:
                if provided[g][name] != dist and (g, name, registry.normalize_dist(dist)) not in lost:
                    report.append(f"{dist}: {res}: the option {g}={name} is already provided by {provided[g][name]}; "
                                  f"this file is ignored")
                continue
            try:
                text = res.read_text()
                node = OmegaConf.create(text)
            except Exception as e:
                report.append(f"{dist}: {res}: not valid YAML ({type(e).__name__}: {_first_line(e)}); the option "
                              f"{g}={name} is unavailable")
                continue
            _name_mismatch(g, name, node, dist, res, report)
            if not _registered:  # a `# @package X` header (e.g. _global_ for experiments) is honoured
                pkg = re.search(r"^#\s*@package\s+(\S+)", text, flags=re.M)
                cs.store(group=g, name=name, node=node, provider=dist, package=pkg.group(1) if pkg else None)
            provided[g][name] = dist
    generated = _store_defaults(cs) if not _registered else {}
    for kind in registry.KINDS:
        for p in registry.available(kind):
            if p.name not in provided[kind]:
                if not _registered:  # no YAML: the option is the generated node (every option, its default)
                    cs.store(group=kind, name=p.name, node=generated.get((kind, p.name)) or {"name": p.name},
                             provider=p.dist)
                provided[kind][p.name] = p.dist
    if not _registered:
        _problems[:] = report
    _registered = True
    return provided


# ---- defaults nodes generated from the Python side ------------------------------------------------

_SKIP = object()


def _config_value(v: Any) -> Any:
    """A default as a config holds it (tuple -> list, dataclass -> mapping, Path -> str), or
    ``_SKIP`` when no config can hold it."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        v = {f.name: getattr(v, f.name) for f in dataclasses.fields(v)}
    if isinstance(v, Mapping):
        out = {str(k): _config_value(x) for k, x in v.items()}
        return _SKIP if any(x is _SKIP for x in out.values()) else out
    if isinstance(v, (list, tuple)):
        items = [_config_value(x) for x in v]
        return _SKIP if any(x is _SKIP for x in items) else items
    if isinstance(v, Path):
        return str(v)
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return _SKIP


def defaults_schema(values: Mapping[str, Any], cls_name: str) -> type:
    """A dataclass (Hydra structured config) of ``values``: one ``typing.Any`` field per key with
    its default (``???`` = required; mutable defaults through ``default_factory``)."""
    fields = []
    for k, v in values.items():
        if isinstance(v, (list, dict)):
            f = dataclasses.field(default_factory=lambda v=v: copy.deepcopy(v))
        else:
            f = dataclasses.field(default=v)
        fields.append((k, Any, f))
    return dataclasses.make_dataclass(cls_name, fields)


def node_defaults(schema: type) -> dict[str, Any]:
    """``{field: default}`` of a core node's dataclass (fields without a default left out)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(schema):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            v = f.default
        elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            v = f.default_factory()  # type: ignore[misc]
        else:
            continue
        v = _config_value(v)
        if v is not _SKIP:
            out[f.name] = v
    return out


def plugin_defaults(kind: str, name: str, factory: Callable[..., Any]) -> dict[str, Any]:
    """``{"name": NAME, option: default, ...}`` of a plugin from its constructor (a required
    option as ``???``; a sensor's ``calibration`` from :class:`~tkc.geometry.SensorCalibration` and
    its ``profile`` from the class attribute it declares, ``Sensor.profile``: a sensor that declares
    none gets ``profile: null`` and a calibration without mm_per_px, center_px, image_size)."""
    from tkc.settings import plugin_options

    out: dict[str, Any] = {"name": name} if kind in registry.KINDS else {}
    for opt, o in plugin_options(factory).items():
        d = o["default"]
        v = "???" if d is inspect.Parameter.empty else _config_value(d)
        if v is not _SKIP:
            out[opt] = v
    declared = getattr(factory, "profile", None)  # Sensor.profile: the geometry the sensor declares
    declared = declared if isinstance(declared, str) else None
    if kind == "sensor" and "calibration" not in out:
        from tkc.geometry import SensorCalibration

        cal = _config_value(SensorCalibration())
        if declared is None:  # nothing declared: the geometry is null until the config sets it (tkc.profiles)
            cal.update(mm_per_px=None, center_px=None, image_size=None)
        out["calibration"] = cal
    if kind == "sensor" and "profile" not in out:
        out["profile"] = declared  # tkc.profiles: the calibration's defaults (sensor.profile=digit)
    return out


def _camel(*parts: str) -> str:
    return "".join(w[:1].upper() + w[1:] for p in parts for w in re.split(r"[^0-9A-Za-z]+", p) if w) + "Defaults"


def _stored(values: Mapping[str, Any], cls_name: str) -> Any:
    """The ConfigStore node of a defaults dataclass: its values, untyped (see the module docs)."""
    return OmegaConf.create(OmegaConf.to_container(OmegaConf.structured(defaults_schema(values, cls_name))))


_generated: dict[tuple[str, str], dict[str, Any]] = {}


def generated_defaults() -> dict[tuple[str, str], dict[str, Any]]:
    """``{(group, name): values}`` of every generated defaults node (group ``""`` for a core node,
    a plugin kind, or ``viz`` for an observer); a plugin that could not be introspected maps to ``{}``."""
    register_plugin_configs()
    return dict(_generated)


def _store_defaults(cs: ConfigStore) -> dict[tuple[str, str], dict[str, Any]]:
    """Store the defaults nodes (once per process); per-plugin failures leave that plugin an empty node."""
    import importlib

    from tkc import settings

    out: dict[tuple[str, str], dict[str, Any]] = {}
    for m in settings.SCHEMA_MODULES:
        try:
            importlib.import_module(m)
        except Exception:  # noqa: BLE001 - reported where the node is validated
            pass
    for node, schema in settings.NODE_SCHEMAS.items():
        if node == "task":  # a selection (conf/task/*.yaml), no defaults node
            continue
        try:
            values = node_defaults(schema)
            cs.store(group=DEFAULTS_GROUP, name=node, node=_stored(values, _camel(node)), provider="tkc")
            out[("", node)] = values
        except Exception:  # noqa: BLE001 - a node that cannot be generated keeps its YAML values only
            cs.store(group=DEFAULTS_GROUP, name=node, node={}, provider="tkc")
            out[("", node)] = {}
    plugins: list[tuple[str, str, str, Callable[[], Any]]] = [
        (kind, p.name, p.dist, (lambda kind=kind, name=p.name: registry.load(kind, name)))
        for kind in registry.KINDS for p in registry.available(kind)]
    try:
        from tkc import events

        plugins += [("viz", n, registry.dist_of(ep)[0], ep.load) for n, ep in sorted(events.available().items())]
    except Exception:  # noqa: BLE001
        pass
    for kind, name, dist, load in plugins:
        try:
            values = plugin_defaults(kind, name, load())
            node = _stored(values, _camel(kind, name))
        except Exception:  # noqa: BLE001 - isolation: a broken plugin never takes tkc down
            values, node = {}, {}
        cs.store(group=f"{DEFAULTS_GROUP}/{kind}", name=name, node=node, provider=dist)
        out[(kind, name)] = values
    _generated.clear()
    _generated.update(out)
    return out
