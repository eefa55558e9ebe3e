"""The layering, enforced: import-linter's contracts in pyproject.toml (``[tool.importlinter]``:
tkc's layers, the core imports no plugin, no plugin imports another, plugins import only tkc's
public API) hold on grimp's graph, which counts imports inside functions too; the graph has no
cycle, and every import of a first-party module inside a function says why (tools/import_graph.py)."""
from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import grimp
import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
PLUGINS = sorted(p.name for p in (REPO / "plugins").iterdir() if (p / "__init__.py").is_file())


def _tool():
    spec = importlib.util.spec_from_file_location("import_graph", REPO / "tools" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def tool():
    return _tool()


@pytest.fixture(scope="module")
def measured(tool):
    return tool.measure(["tkc", *tool.PLUGINS])


def _contracts() -> list[dict]:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]


def test_plugins_are_found():
    assert {"tkc_classic", "tkc_sim", "tkc_dino"} <= set(PLUGINS)


def test_the_import_contracts_hold(capsys):
    from importlinter.cli import lint_imports

    code = lint_imports(config_filename=str(REPO / "pyproject.toml"), no_cache=True)
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"Contracts: {len(_contracts())} kept, 0 broken." in out


def test_every_plugin_is_under_the_plugin_contracts():
    by_id = {c["id"]: c for c in _contracts()}
    assert set(by_id["core-no-plugin"]["forbidden_modules"]) == set(PLUGINS)
    assert set(by_id["plugins-independent"]["modules"]) == set(PLUGINS)
    api = set(by_id["plugin-api"]["source_modules"]) | set(by_id["command-api"]["source_modules"])
    assert api == set(PLUGINS)


def test_every_core_module_has_a_layer(measured):
    """A new module of tkc must be placed in a layer (an unlisted module escapes the contract)."""
    (layers,) = [c["layers"] for c in _contracts() if c["id"] == "layers"]
    listed = [m.strip() for layer in layers for m in layer.replace("|", ":").split(":")]
    assert len(listed) == len(set(listed)), "a module is listed in two layers"
    covered = lambda m: any(m == x or m.startswith(x + ".") for x in listed)  # noqa: E731
    core = [m for m in measured["modules"] if m.startswith("tkc.")]
    assert [m for m in core if not covered(m) and m not in ("tkc.eval",)] == []


def test_the_import_graph_has_no_cycle(measured):
    assert measured["cycles"] == []


def test_every_import_inside_a_function_says_why(measured):
    """Only ``# import-inside: REASON`` imports (a heavy third-party module's startup time) remain."""
    bare = [f"{m}:{line} imports {name}" for m, v in measured["inside"].items() for line, name, ok in v if not ok]
    assert bare == []


def test_the_tool_finds_a_cycle_and_leaves_a_chain(tool):
    g = grimp.ImportGraph()
    for a, b in [("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.c", "p.d"), ("p.e", "p.e")]:
        g.add_import(importer=a, imported=b)
    assert tool.cycles(g) == [["p.a", "p.b", "p.c"], ["p.e"]]
    g.remove_import(importer="p.c", imported="p.a")
    assert tool.cycles(g) == [["p.e"]]


def test_the_tool_sees_a_reason_in_the_import_block_above(tool):
    lines = ["def f():", "    # import-inside: torch", "    from tkc import loop", "    from tkc import app",
             "    x = 1", "    from tkc import cli"]
    assert [tool._explained(lines, n) for n in (3, 4, 6)] == [True, True, False]


def test_the_tool_prints_the_numbers(tool, capsys):
    assert tool.main(["tkc"]) == 0
    out = capsys.readouterr().out
    assert "cycles: 0" in out and "modules: " in out and "imports inside functions: " in out


def _imports(path: Path) -> set[str]:
    """Top-level package names imported anywhere in a file (also inside functions)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_the_template_plugin_imports_no_builtin_plugin():
    """(the template is not a package of the distribution, so import-linter does not see it)"""
    root = REPO / "plugins" / "tkc-plugin-template"
    assert sorted(f"{f.relative_to(REPO)}" for f in root.rglob("*.py") if _imports(f) & set(PLUGINS)) == []
