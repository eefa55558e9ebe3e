"""Measure tkc's import graph: modules, lines, imports inside functions, cycles.

    python tools/import_graph.py                 # tkc and the built-in plugins
    python tools/import_graph.py tkc --list      # one package; list each function-level import

The graph is grimp's (what import-linter checks), built from the source tree, so it counts every
import wherever it sits; "inside functions" are the imports of a first-party module (tkc or a
built-in plugin) found by `ast` in a function body, with `# import-inside: REASON` on the line
or in the block of imports and comments right above it counted as explained. A cycle is a strongly connected component of more than
one module (plus a module importing itself), found with Tarjan's algorithm.
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

import grimp

REPO = Path(__file__).resolve().parents[1]
PLUGINS = sorted(p.name for p in (REPO / "plugins").iterdir()
                 if p.name.startswith("tkc_") and (p / "__init__.py").is_file())
REASON = "import-inside:"


def _source_paths() -> list[str]:
    """sys.path entries under which every first-party package is found from source."""
    return [str(REPO), str(REPO / "plugins")]


def build_graph(packages: list[str]) -> grimp.ImportGraph:
    """grimp's graph of the given top-level packages (external imports left out)."""
    for p in reversed(_source_paths()):
        if p not in sys.path:
            sys.path.insert(0, p)
    return grimp.build_graph(*packages, cache_dir=None)


def _file_of(module: str) -> Path | None:
    top, *rest = module.split(".")
    root = REPO / "tkc" if top == "tkc" else REPO / "plugins" / top
    if top == "tkc" and rest[:1] == ["conf"]:
        return None
    base = root.joinpath(*rest)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _explained(lines: list[str], lineno: int) -> bool:
    """Whether the import on 1-based ``lineno`` or a comment or import line in the block right
    above it (the function's group of imports) carries a ``# import-inside: REASON``."""
    i = lineno - 1
    while i >= 0:
        text = lines[i].strip()
        if REASON in text:
            return True
        if i < lineno - 1 and not text.startswith(("#", "from ", "import ")):
            return False
        i -= 1
    return False


def function_imports(module: str, first_party: set[str]) -> list[tuple[int, str, bool]]:
    """(line, imported module, explained) of each first-party import inside a function body."""
    path = _file_of(module)
    if path is None:
        return []
    text = path.read_text()
    lines = text.splitlines()
    out = []
    for fn in ast.walk(ast.parse(text)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    pkg = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
                    for _ in range(node.level - 1):
                        pkg = pkg.rsplit(".", 1)[0]
                    names = [f"{pkg}.{node.module}" if node.module else pkg]
                elif node.module:
                    names = [node.module]
            for name in names:
                if name.split(".")[0] in first_party:
                    out.append((node.lineno, name, _explained(lines, node.lineno)))
    return sorted(set(out))


def cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components with more than one module, largest first (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.find_modules_directly_imported_by(v):
                out.append(sorted(comp))

    for m in sorted(graph.modules):
        if m not in index:
            visit(m)
    return sorted(out, key=lambda c: (-len(c), c))


def measure(packages: list[str]) -> dict:
    """Every number the report prints, as a dict (tests read it)."""
    graph = build_graph(packages)
    modules = sorted(m for m in graph.modules if _file_of(m) is not None)
    first = set(packages)
    inside = {m: function_imports(m, first) for m in modules}
    lines = sum(len(_file_of(m).read_text().splitlines()) for m in modules)
    return {
        "modules": modules,
        "lines": lines,
        "imports": sum(len(graph.find_modules_directly_imported_by(m)) for m in modules),
        "inside": {m: v for m, v in inside.items() if v},
        "cycles": cycles(graph),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packages", nargs="*", help="top-level packages (default: tkc and the plugins)")
    ap.add_argument("--list", action="store_true", help="list every import inside a function")
    args = ap.parse_args(argv)
    m = measure(args.packages or ["tkc", *PLUGINS])
    inside = [(mod, *i) for mod, v in m["inside"].items() for i in v]
    explained = sum(1 for *_, ok in inside if ok)
    print(f"modules: {len(m['modules'])}")
    print(f"lines: {m['lines']}")
    print(f"first-party imports (module -> module): {m['imports']}")
    print(f"first-party imports inside functions: {len(inside)} "
          f"({explained} with a '# {REASON}' reason, {len(inside) - explained} without)")
    print(f"cycles: {len(m['cycles'])}" + (f" (largest: {len(m['cycles'][0])} modules)"
                                           if m["cycles"] else ""))
    for c in m["cycles"]:
        print(f"  cycle of {len(c)}: {', '.join(c)}")
    if args.list:
        for mod, line, name, ok in inside:
            print(f"  {mod}:{line} imports {name}" + ("" if ok else "  (no reason given)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
