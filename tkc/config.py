"""Hydra config assembly: tkc's own conf/ plus the config options plugins contribute.

A third-party package contributes options in one of two ways, both without touching tkc:
  * a ``tkc.conf`` entry point naming a package whose folders are config groups
    (``descriptor/NAME.yaml`` ...): every YAML there becomes an option;
  * nothing at all: a registered plugin without a YAML gets the option ``{name: NAME}``
    (its constructor defaults).
"""
from __future__ import annotations

from importlib import resources
from typing import Iterator

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from tkc import registry

CONFIG_MODULE = "tkc.conf"
GROUPS = (*registry.KINDS, "task", "experiment")
_registered = False


def _yaml_options(module: str) -> Iterator[tuple[str, str, object]]:
    """(group, option, resource) for each ``<group>/<option>.yaml`` in a package."""
    try:
        root = resources.files(module)
    except (ModuleNotFoundError, TypeError):
        return
    for group in GROUPS:
        d = root / group
        if not d.is_dir():
            continue
        for f in d.iterdir():
            if f.name.endswith(".yaml"):
                yield group, f.name[: -len(".yaml")], f


def builtin_options() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {g: set() for g in GROUPS}
    for g, name, _ in _yaml_options(CONFIG_MODULE):
        out[g].add(name)
    return out


def register_plugin_configs() -> dict[str, dict[str, str]]:
    """Store contributed options in Hydra's ConfigStore; returns ``{group: {option: provider}}``."""
    global _registered
    have = builtin_options()
    provided: dict[str, dict[str, str]] = {g: {n: "tkc" for n in names} for g, names in have.items()}
    cs = ConfigStore.instance()
    for dist, module in registry.config_packages():
        for g, name, res in _yaml_options(module):
            if name in provided[g]:
                continue
            node = OmegaConf.create(res.read_text())
            if not _registered:
                cs.store(group=g, name=name, node=node, provider=dist)
            provided[g][name] = dist
    for kind in registry.KINDS:
        for p in registry.available(kind):
            if p.name not in provided[kind]:
                if not _registered:
                    cs.store(group=kind, name=p.name, node={"name": p.name}, provider=p.dist)
                provided[kind][p.name] = p.dist
    _registered = True
    return provided
