"""Hydra config assembly: tkc's own conf/ plus the config options plugins contribute.

A third-party package contributes options in one of two ways, both without touching tkc:
  * a ``tkc.conf`` entry point naming a package whose folders are config groups
    (``descriptor/NAME.yaml`` ...): every YAML there becomes an option;
  * nothing at all: a registered plugin without a YAML gets the option ``{name: NAME}``
    (its constructor defaults).

A broken contribution never takes the others down: a conf package that fails to import (a
missing dependency, OpenCV's missing libGL ...), a YAML that does not parse, a YAML whose
``name:`` is not its file name, or an option another distribution already provides is reported
as one line naming the distribution and the file (:func:`problems`; ``tkc`` prints them as
warnings) and skipped. tkc's own options win a clash; among plugins the distribution that wins
the entry-point clash (:func:`tkc.registry.dist_rank`) provides the option.
"""
from __future__ import annotations

import re
from importlib import resources
from typing import Iterator

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from tkc import registry

CONFIG_MODULE = "tkc.conf"
GROUPS = (*registry.KINDS, "task", "experiment")
_registered = False
_problems: list[str] = []


def problems() -> list[str]:
    """One line per broken or clashing plugin contribution (registry clashes included)."""
    register_plugin_configs()
    return [*registry.problems(), *_problems]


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


def builtin_options() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {g: set() for g in GROUPS}
    for g, name, _ in _yaml_options(CONFIG_MODULE):
        out[g].add(name)
    return out


def _first_line(e: BaseException) -> str:
    return (str(e).strip().splitlines() or [type(e).__name__])[0].strip()


def _name_mismatch(g: str, name: str, node: object, dist: str, res: object, report: list[str]) -> None:
    if g not in registry.KINDS or not hasattr(node, "get"):
        return
    sel = node.get("name")  # type: ignore[union-attr]
    if sel is not None and str(sel) != name:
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
    for kind in registry.KINDS:
        for p in registry.available(kind):
            if p.name not in provided[kind]:
                if not _registered:
                    cs.store(group=kind, name=p.name, node={"name": p.name}, provider=p.dist)
                provided[kind][p.name] = p.dist
    if not _registered:
        _problems[:] = report
    _registered = True
    return provided
