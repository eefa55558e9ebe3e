"""Where a config value came from: the override that set it, or the YAML file of the option that
states it (for the one-sentence errors of :func:`tkc.settings.validate`).

Inside a Hydra job, :func:`value_source` returns ``key -> "the override loop.tau_mm=-1"`` or
``key -> "conf/experiment/stress.yaml"`` (the last-applied of the selected experiment, the node's
selected option and the primary config that states the key), or None where the value is a Python
default (the generated ``tkc_defaults`` nodes).
"""
from __future__ import annotations

import re
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import yaml

from tkc import registry

#: the config package shipped with tkc (shown as ``conf/...``, the repository's folder)
CONF = "tkc.conf"


def _override_key(o: str) -> str:
    return o.split("=", 1)[0].lstrip("+~")


def _has(node: Any, path: list[str]) -> bool:
    for p in path:
        if not isinstance(node, dict) or p not in node:
            return False
        node = node[p]
    return True


def _package(text: str) -> str | None:
    m = re.search(r"^#\s*@package\s+(\S+)", text, flags=re.M)
    return m.group(1) if m else None


def _files(rel: str, sources: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """``(shown name, text)`` of ``rel`` (``experiment/stress.yaml``) in the search path's folders."""
    out = []
    for kind, where in sources:
        try:
            f = (resources.files(where) / rel) if kind == "pkg" else (Path(where) / rel)
            if f.is_file():
                shown = f"conf/{rel}" if kind == "pkg" and where == CONF else str(f)
                out.append((shown, f.read_text()))
        except Exception:  # noqa: BLE001 - an unreadable source names nothing
            continue
    return out


def find(key: str, overrides: list[str], choices: dict[str, Any], config_name: str,
         sources: list[tuple[str, str]]) -> str | None:
    """Where the value of dotted ``key`` (``task.keypoints_uv[1][0]``) came from, or None."""
    path = re.sub(r"\[\d+\]", "", key).split(".")
    dotted = ".".join(path)
    for o in reversed(overrides):  # the last override of a key wins
        k = _override_key(o)
        if k in choices:  # a group selection (descriptor=sift) sets no value itself
            continue
        if dotted == k or dotted.startswith(k + "."):
            return f"the override {o}"
    candidates: list[tuple[str, list[str]]] = []
    exp = choices.get("experiment")
    if exp:
        candidates.append((f"experiment/{exp}.yaml", path))
    if choices.get(path[0]):
        candidates.append((f"{path[0]}/{choices[path[0]]}.yaml", path[1:]))
    candidates.append((f"{config_name}.yaml", path))
    for rel, sub in candidates:
        for shown, text in _files(rel, sources):
            try:
                node = yaml.safe_load(text) or {}
            except yaml.YAMLError:
                continue
            pkg = _package(text)
            if rel.startswith("experiment/") and pkg != "_global_":
                continue
            if _has(node, sub):
                return shown
    return None


def value_source() -> Callable[[str], str | None] | None:
    """The current Hydra job's ``key -> source`` (None outside a Hydra job)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        overrides = [str(o) for o in hc.overrides.task]
        choices = {str(k): v for k, v in hc.runtime.choices.items()}
        config_name = str(hc.job.config_name or "config")
        sources: list[tuple[str, str]] = []
        for s in reversed(list(hc.runtime.config_sources)):  # the last source listed is searched first
            if str(s.schema) in ("pkg", "file") and str(s.path):
                sources.append((str(s.schema), str(s.path)))
        sources += [("pkg", module) for _, module in registry.config_packages()]
    except Exception:  # noqa: BLE001 - provenance is a courtesy: never the reason a job fails
        return None
    return lambda key: find(key, overrides, choices, config_name, sources)
