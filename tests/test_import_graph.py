"""The layering: tkc's core imports no plugin, and no plugin imports another plugin (plugins
reach each other only through the registry's entry points)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PLUGINS = sorted(p.name for p in (REPO / "plugins").iterdir() if (p / "__init__.py").is_file())


def _imports(path: Path) -> set[str]:
    """Top-level package names imported anywhere in a file (also inside functions)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def _offenders(root: Path, forbidden: set[str]) -> list[str]:
    return sorted(f"{f.relative_to(REPO)} imports {', '.join(sorted(_imports(f) & forbidden))}"
                  for f in root.rglob("*.py") if _imports(f) & forbidden)


def test_plugins_are_found():
    assert {"tkc_classic", "tkc_sim", "tkc_dino"} <= set(PLUGINS)


def test_the_core_imports_no_plugin():
    assert _offenders(REPO / "tkc", set(PLUGINS)) == []


@pytest.mark.parametrize("plugin", PLUGINS)
def test_no_plugin_imports_another_plugin(plugin):
    assert _offenders(REPO / "plugins" / plugin, set(PLUGINS) - {plugin}) == []


def test_the_template_plugin_imports_no_builtin_plugin():
    assert _offenders(REPO / "plugins" / "tkc-plugin-template", set(PLUGINS)) == []
