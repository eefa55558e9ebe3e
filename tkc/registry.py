"""Entry-point plugin registry.

Groups: ``tkc.descriptor``, ``tkc.correspondence``, ``tkc.solver``, ``tkc.search``,
``tkc.refiner``, ``tkc.verifier``, ``tkc.sensor``, ``tkc.robot`` (plugins), ``tkc.conf`` (packages holding Hydra config groups) and
``tkc.command`` (extra ``tkc`` subcommands). Built-in plugins use the same entry points as
third-party ones. A plugin that fails to import is reported, not fatal to the others.

Two distributions registering one name in a group: the winner is explicit, never entry-point
order -- a distribution listed in ``$TKC_PLUGIN_PREFER`` (comma-separated, first listed wins),
else tkc's own (:data:`BUILTIN_DIST`), else the alphabetically first distribution. The clash is
one warning when the name is used (:func:`warn_clash`: built, run, loaded as a command or
observer) and listed by ``tkc plugins`` (:func:`problems`). This module is the one owner of
discovery: observers (``tkc.observer``) and commands are found here too. An entry point in a
``tkc.*`` group tkc does not know (a misspelt ``tkc.descriptors``) is one warning naming the known
groups (:func:`unknown_groups`).

The key ``name`` of a plugin's config node selects the plugin (the entry-point name). A plugin
whose constructor has its own parameter called ``name`` receives it from the key ``name_``
(``sensor.name_=...``): the selector never collides with an option (:data:`NAME_OPTION`).
"""
from __future__ import annotations

import difflib
import inspect
import os
import random
import re
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from tkc.errors import ConfigError, TkcError
from tkc.validation import NAME_OPTION, _disp, _prechecked, check_options  # noqa: F401 - registry.NAME_OPTION

KINDS = ("descriptor", "correspondence", "solver", "search", "refiner", "verifier", "sensor", "robot")
GROUP_PREFIX = "tkc."
#: the distribution that ships tkc and its built-in plugins (not ``tkc``: PyPI's ``tkc`` is unrelated).
BUILTIN_DIST = "tkc-tactile"
#: environment variable listing distributions that win a name clash (``dist1,dist2``).
PREFER_ENV = "TKC_PLUGIN_PREFER"
#: every entry-point group tkc reads.
GROUPS = (*(GROUP_PREFIX + k for k in KINDS), "tkc.conf", "tkc.command", "tkc.observer",
          "tkc.reconstruction")  # the last: tkc.shape's gel models (tkc.shape.model)

_warned: set[str] = set()


@dataclass
class PluginInfo:
    """One registered plugin."""

    kind: str
    name: str
    value: str
    dist: str
    version: str

    @property
    def group(self) -> str:
        return GROUP_PREFIX + self.kind


@dataclass(frozen=True)
class PluginChoice:
    """The plugin selected for one kind (``descriptor=sift``): its name and its options, checked
    against its constructor (:func:`tkc.validation.check_options`; its own ``name`` option as ``name``).
    :func:`build` constructs it from these options as they are (they are not checked again)."""

    kind: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)

    def as_config(self) -> dict[str, Any]:
        """The config node again (``{"name": NAME, **options}``), as :func:`build` takes it."""
        return {"name": self.name, **{_disp(k): v for k, v in self.options.items()}}


@dataclass
class BuildContext:
    """What a plugin may need beyond its own options.

    Attributes:
        task: the task config node (``name``, ``object``, ``keypoints``, ...).
        seed: the run's seed.
        run_dir: the run folder (Hydra's output dir).
        shared: objects shared by the plugins of one run (the simulator keeps its world here).
        calibration: the sensor calibration (a :class:`tkc.geometry.SensorCalibration`).
    """

    task: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    run_dir: Path = Path(".")
    shared: dict[str, Any] = field(default_factory=dict)
    calibration: Any = None

    def rng(self, stream: str) -> np.random.Generator:
        """A generator seeded by the run seed and a stream name (independent per consumer)."""
        return np.random.default_rng([self.seed, *stream.encode()])


def normalize_dist(name: str) -> str:
    """PEP 503 normalised distribution name (``TKC_Tactile`` -> ``tkc-tactile``)."""
    return re.sub(r"[-_.]+", "-", str(name)).lower()


def dist_of(ep: metadata.EntryPoint) -> tuple[str, str]:
    """``(distribution name, version)`` of an entry point (``"?"`` where unknown)."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "?", "?"
    try:
        return str(dist.metadata["Name"] or "?"), str(dist.version or "?")
    except Exception:  # a damaged dist-info must not take down the listing
        return "?", "?"


def dist_rank(dist: str) -> tuple[int, int, str]:
    """Sort key deciding a name clash: preferred (``$TKC_PLUGIN_PREFER``), built-in, then by name."""
    prefer = [normalize_dist(d) for d in os.environ.get(PREFER_ENV, "").split(",") if d.strip()]
    d = normalize_dist(dist)
    return (prefer.index(d) if d in prefer else len(prefer), 0 if d == BUILTIN_DIST else 1, d)


def _resolve(group: str) -> tuple[dict[str, metadata.EntryPoint], dict[str, list[metadata.EntryPoint]]]:
    """``({name: winning entry point}, {name: [entry points of other distributions]})``."""
    by_name: dict[str, dict[str, metadata.EntryPoint]] = {}
    for ep in metadata.entry_points(group=group):
        # the same dist can appear twice (editable + path): keep its first
        by_name.setdefault(ep.name, {}).setdefault(normalize_dist(dist_of(ep)[0]), ep)
    win: dict[str, metadata.EntryPoint] = {}
    lost: dict[str, list[metadata.EntryPoint]] = {}
    for name, per_dist in by_name.items():
        ranked = [per_dist[d] for d in sorted(per_dist, key=dist_rank)]
        win[name] = ranked[0]
        if len(ranked) > 1:
            lost[name] = ranked[1:]
    return win, lost


def _entry_points(group: str) -> list[metadata.EntryPoint]:
    return list(_resolve(group)[0].values())


def clashes(group: str) -> dict[str, tuple[str, list[str]]]:
    """``{name: (winning dist, [other dists])}`` for names registered by several distributions."""
    win, lost = _resolve(group)
    return {n: (dist_of(win[n])[0], [dist_of(e)[0] for e in eps]) for n, eps in lost.items()}


def clash_line(group: str, name: str) -> str | None:
    """The sentence saying which distribution's ``name`` in ``group`` is used and why, or None
    when only one distribution registers it."""
    c = clashes(group).get(name)
    if c is None:
        return None
    winner, others = c
    prefer = {normalize_dist(d) for d in os.environ.get(PREFER_ENV, "").split(",") if d.strip()}
    why = (f"listed in ${PREFER_ENV}" if normalize_dist(winner) in prefer
           else "the built-in wins" if normalize_dist(winner) == BUILTIN_DIST else "first by name")
    return (f"{group} {name!r} is registered by {winner} and {', '.join(others)}; using {winner}'s "
            f"({why}; set {PREFER_ENV}={others[0]} to use the other); the other's option YAML "
            f"for {name!r}, if any, is ignored")


def problems() -> list[str]:
    """One line per name registered by several distributions (which one is used, and why)."""
    return [line for group in GROUPS if group != "tkc.conf"
            for name in sorted(clashes(group)) if (line := clash_line(group, name))]


def warn_once(line: str) -> None:
    """``tkc: warning: LINE`` on stderr, once per process."""
    if line not in _warned:
        _warned.add(line)
        print(f"tkc: warning: {line}", file=sys.stderr)


def warn_clash(group: str, name: str) -> None:
    """Warn (once) that ``name`` in ``group`` is registered by several distributions: called
    where the name is used, so a clash on a name a command does not use says nothing."""
    line = clash_line(group, name)
    if line:
        warn_once(line)


def unknown_groups() -> list[str]:
    """One line per distribution registering entry points in a ``tkc.*`` group tkc does not read."""
    out = []
    eps = metadata.entry_points()
    for group in sorted(g for g in eps.groups if g.startswith(GROUP_PREFIX) and g not in GROUPS):
        by_dist: dict[str, list[str]] = {}
        for ep in eps.select(group=group):
            by_dist.setdefault(dist_of(ep)[0], []).append(ep.name)
        close = difflib.get_close_matches(group, GROUPS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        for dist, names_ in sorted(by_dist.items()):
            out.append(f"{dist} registers {', '.join(map(repr, sorted(names_)))} in the unknown entry-point group "
                       f"{group!r}, which tkc ignores; {hint}tkc reads {', '.join(GROUPS)}")
    return out


def warn_unknown_groups() -> None:
    for line in unknown_groups():
        warn_once(line)


def winners(group: str) -> dict[str, metadata.EntryPoint]:
    """``{name: the entry point used}`` of any tkc group (the clash policy applied)."""
    return _resolve(group)[0]


def available(kind: str) -> list[PluginInfo]:
    """Registered plugins of one kind, sorted by name."""
    _check_kind(kind)
    out = []
    for ep in _entry_points(GROUP_PREFIX + kind):
        out.append(PluginInfo(kind, ep.name, ep.value, *dist_of(ep)))
    return sorted(out, key=lambda p: p.name)


def info(kind: str, name: str) -> PluginInfo | None:
    """The plugin ``kind=name`` that is used (a clash's winner), or None when none is registered."""
    _check_kind(kind)
    ep = _resolve(GROUP_PREFIX + kind)[0].get(name)
    return None if ep is None else PluginInfo(kind, ep.name, ep.value, *dist_of(ep))


def names(kind: str) -> list[str]:
    return [p.name for p in available(kind)]


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ConfigError(f"unknown plugin kind {kind!r}; kinds are {', '.join(KINDS)}")


def load(kind: str, name: str) -> Callable[..., Any]:
    """The factory registered as ``name`` in group ``tkc.<kind>``."""
    _check_kind(kind)
    eps = {ep.name: ep for ep in _entry_points(GROUP_PREFIX + kind)}
    if name not in eps:
        have = ", ".join(sorted(eps)) or "none"
        raise ConfigError(
            f"unknown {kind} {name!r}; available {kind}s: {have} "
            f"(install the package that provides it, or pick one with {kind}=NAME)"
        )
    try:
        return eps[name].load()
    except Exception as e:  # a broken plugin must not look like a tkc bug
        dist, version = dist_of(eps[name])
        raise ConfigError(f"{kind} plugin {name!r} ({eps[name].value}, from {dist} {version}) failed to import"
                          f"{where(e)}: {type(e).__name__}: {e}") from e


def where(e: BaseException) -> str:
    """`` at FILE:LINE`` of the innermost frame of an exception's traceback (``""`` if none)."""
    import traceback

    tb = traceback.extract_tb(e.__traceback__)
    if isinstance(e, SyntaxError) and e.filename:
        return f" at {e.filename}:{e.lineno}"
    return f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""


def build(kind: str, cfg: Mapping[str, Any] | PluginChoice, context: BuildContext | None = None) -> Any:
    """Instantiate the plugin named by ``cfg['name']`` with the other keys as options, checked
    against its constructor (:func:`tkc.validation.check_options`: the one place options are
    checked), or a :class:`PluginChoice` of ``tkc.settings.validate`` with its checked options.

    Raises:
        ConfigError: unknown plugin, unknown or invalid option.
    """
    if isinstance(cfg, PluginChoice):
        name, kwargs = cfg.name, dict(cfg.options)
        factory = load(kind, name)
    else:
        cfg = dict(cfg)
        if "name" not in cfg:
            raise ConfigError(f"the {kind} config has no 'name'; set {kind}=NAME (one of: {', '.join(names(kind))})")
        name = str(cfg.pop("name"))
        factory = load(kind, name)
        kwargs = check_options(factory, cfg, kind, label=f"{kind} {name!r}")
    warn_clash(GROUP_PREFIX + kind, name)
    try:
        if "context" in inspect.signature(factory).parameters:
            kwargs["context"] = context or BuildContext()
    except (TypeError, ValueError):  # no introspectable signature
        pass
    _prechecked.append(factory)  # the options were just checked: the plugin's @checked does not repeat it
    try:
        return instantiate(kind, name, factory, kwargs)
    finally:
        _prechecked.pop()


def instantiate(kind: str, name: str, factory: Any, kwargs: dict[str, Any]) -> Any:
    """``factory(**kwargs)`` named ``name``: a plugin's own TkcError passes through; a TypeError or
    ValueError becomes one ConfigError naming the plugin and its options."""
    try:
        obj = factory(**kwargs)
    except TkcError:
        raise
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{kind} {name!r}: invalid options {cfg_repr(kwargs)}: {e}") from e
    try:
        obj.name = name
    except AttributeError:
        pass
    return obj


def fingerprint(kind: str, name: str) -> dict[str, str]:
    """What identifies a plugin's code: its distribution, version and a hash of the ``.py`` files
    of the package that holds it (so an edited editable install changes it too). Used in cache
    keys (:func:`tkc.eval.cache.matches_key`)."""
    import hashlib
    import sys

    _check_kind(kind)
    ep = {e.name: e for e in _entry_points(GROUP_PREFIX + kind)}.get(name)
    if ep is None:
        return {"plugin": f"{kind}={name}", "dist": "?", "version": "?", "code": "?"}
    dist, version = dist_of(ep)
    h = hashlib.sha1()
    try:
        load(kind, name)
        mod = sys.modules[ep.value.split(":")[0]]
        top = sys.modules[mod.__name__.split(".")[0]]
        root = Path(getattr(top, "__file__", None) or mod.__file__).parent
        for f in sorted(root.rglob("*.py"))[:500]:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
        code = h.hexdigest()[:16]
    except Exception:  # not importable / no files: the version still counts
        code = "?"
    return {"plugin": f"{kind}={name}", "dist": dist, "version": version, "code": code}


def cfg_repr(cfg: Mapping[str, Any]) -> str:
    return "{" + ", ".join(f"{k}={v!r}" for k, v in cfg.items() if k != "context") + "}"


def config_packages() -> list[tuple[str, str]]:
    """``(dist, module)`` of every package registered under ``tkc.conf``, in clash-winning order."""
    eps = [ep for ep in metadata.entry_points(group="tkc.conf")]
    seen: dict[tuple[str, str], None] = {}
    for ep in eps:
        seen.setdefault((dist_of(ep)[0], ep.value), None)
    return sorted(seen, key=lambda dm: dist_rank(dm[0]))


def commands() -> dict[str, metadata.EntryPoint]:
    """Extra subcommands registered under ``tkc.command``: name -> entry point of ``main(argv) -> int``."""
    return winners("tkc.command")


def observers() -> dict[str, metadata.EntryPoint]:
    """Observers of the loop's events registered under ``tkc.observer``: name -> entry point."""
    return winners("tkc.observer")


def observer_names(viz: Any) -> list[str]:
    """The observers a ``viz`` node selects (``observers: [a, b]`` or ``observers: a,b``)."""
    if not viz:
        return []
    names = viz.get("observers") if isinstance(viz, Mapping) else None
    if names is None:
        return []
    if isinstance(names, str):
        names = [n for n in names.replace(" ", "").split(",") if n]
    return [str(n) for n in names]


def load_observer(name: str) -> Callable[..., Any]:
    """The factory of observer ``name``: a ``tkc.observer`` entry point (the clash policy of every
    kind) or an unregistered ``module:Class``.

    Raises:
        ConfigError: an unknown observer (the registered ones listed) or one that fails to import.
    """
    eps = dict(observers())
    if name not in eps and ":" in name:  # an unregistered observer given as module:attribute
        eps[name] = metadata.EntryPoint(name=name, value=name, group="tkc.observer")
    if name not in eps:
        raise ConfigError(f"unknown observer {name!r} in viz.observers; available: {', '.join(sorted(eps)) or 'none'} "
                          f"(install the package that provides it, or give one as module:Class)")
    warn_clash("tkc.observer", name)
    try:
        return eps[name].load()
    except Exception as e:
        raise ConfigError(f"observer plugin {name!r} ({eps[name].value}) failed to import: {e}") from e


def observer_options(name: str, factory: Callable[..., Any], viz: Mapping[str, Any]) -> dict[str, Any]:
    """The options observer ``name`` is given from a ``viz`` node: the shared keys (``viz.save``)
    its constructor takes, then its own node ``viz.<name>`` (every key: an unknown one is an error)."""
    params = inspect.signature(factory).parameters
    own = viz.get(name) if isinstance(viz.get(name), Mapping) else {}
    shared = {k: v for k, v in viz.items() if k != "observers" and not isinstance(v, Mapping) and k in params}
    return {**shared, **own}


def provenance(kind: str, name: str) -> dict[str, str]:
    """``{name, value, dist, version}`` of the plugin ``kind=name`` that is used (the class
    actually built, after the clash policy): what run headers, summaries and tables show."""
    p = info(kind, name)
    if p is None:
        return {"name": name, "value": "?", "dist": "?", "version": "?"}
    return {"name": p.name, "value": p.value, "dist": p.dist, "version": p.version}


def provenance_label(kind: str, prov: Mapping[str, str], choice: str | None = None) -> str:
    """``solver=ransac`` for a built-in plugin; ``solver=ransac (fancy.s:Fancy from fancy-solvers
    1.0)`` for another distribution's; a preset's choice (``dino_vits8``) is kept as chosen."""
    label = f"{kind}={choice or prov.get('name', '?')}"
    if normalize_dist(prov.get("dist", "?")) == BUILTIN_DIST:
        return label
    return f"{label} ({prov.get('value', '?')} from {prov.get('dist', '?')} {prov.get('version', '?')})"


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch."""
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
