"""Entry-point plugin registry.

Groups: ``tkc.descriptor``, ``tkc.correspondence``, ``tkc.solver``, ``tkc.sensor``,
``tkc.robot`` (plugins), ``tkc.conf`` (packages holding Hydra config groups) and
``tkc.command`` (extra ``tkc`` subcommands). Built-in plugins use the same entry points as
third-party ones. A plugin that fails to import is reported, not fatal to the others.
"""
from __future__ import annotations

import inspect
import random
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from tkc.errors import ConfigError

KINDS = ("descriptor", "correspondence", "solver", "sensor", "robot")
GROUP_PREFIX = "tkc."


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


def _entry_points(group: str) -> list[metadata.EntryPoint]:
    eps = metadata.entry_points(group=group)
    seen: dict[str, metadata.EntryPoint] = {}
    for ep in eps:  # the same dist can appear twice (editable + path); keep the first
        seen.setdefault(ep.name, ep)
    return list(seen.values())


def available(kind: str) -> list[PluginInfo]:
    """Registered plugins of one kind, sorted by name."""
    _check_kind(kind)
    out = []
    for ep in _entry_points(GROUP_PREFIX + kind):
        dist = getattr(ep, "dist", None)
        out.append(
            PluginInfo(kind, ep.name, ep.value, dist.metadata["Name"] if dist else "?", dist.version if dist else "?")
        )
    return sorted(out, key=lambda p: p.name)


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
        raise ConfigError(f"{kind} plugin {name!r} ({eps[name].value}) failed to import: {e}") from e


def build(kind: str, cfg: Mapping[str, Any], context: BuildContext | None = None) -> Any:
    """Instantiate the plugin named by ``cfg['name']`` with the other keys as options.

    Raises:
        ConfigError: unknown plugin, unknown or invalid option.
    """
    cfg = dict(cfg)
    if "name" not in cfg:
        raise ConfigError(f"the {kind} config has no 'name'; set {kind}=NAME (one of: {', '.join(names(kind))})")
    name = str(cfg.pop("name"))
    factory = load(kind, name)
    sig = inspect.signature(factory)
    params = sig.parameters
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in params.values())
    allowed = [p for p in params if p not in ("self", "context") and params[p].kind is not inspect.Parameter.VAR_KEYWORD]
    unknown = [k for k in cfg if k not in params and not takes_kwargs]
    if unknown:
        raise ConfigError(
            f"{kind} {name!r} has no option {', '.join(map(repr, unknown))}; its options are: "
            f"{', '.join(allowed) or 'none'}"
        )
    if "context" in params:
        cfg["context"] = context or BuildContext()
    try:
        obj = factory(**cfg)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{kind} {name!r}: invalid options {cfg_repr(cfg)}: {e}") from e
    try:
        obj.name = name
    except AttributeError:
        pass
    return obj


def cfg_repr(cfg: Mapping[str, Any]) -> str:
    return "{" + ", ".join(f"{k}={v!r}" for k, v in cfg.items() if k != "context") + "}"


def config_packages() -> list[tuple[str, str]]:
    """``(dist, module)`` of every package registered under ``tkc.conf``."""
    return [(getattr(ep, "dist", None) and ep.dist.metadata["Name"] or "?", ep.value) for ep in _entry_points("tkc.conf")]


def commands() -> dict[str, metadata.EntryPoint]:
    """Extra subcommands registered under ``tkc.command``: name -> entry point of ``main(argv) -> int``."""
    return {ep.name: ep for ep in _entry_points("tkc.command")}


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch."""
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
