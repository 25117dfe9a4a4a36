"""The package layout: no import circle between modules (nor between subpackages), no big files.

The import graph is read from the source with ``ast`` (nothing is imported): every ``import``
and ``from ... import`` statement, at module level or inside a function, absolute or relative.
``from package import name`` counts as an import of the submodule ``package.name`` when that is
a module, else of ``package`` itself.
"""
from __future__ import annotations

import ast
from pathlib import Path


SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "quadfront"
MAX_LINES = 600
#: Edges of a known circle left out of the graph (none: every edge counts).
KNOWN_CIRCLE_EDGES: set[tuple[str, str]] = set()


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package (a package is its __init__)."""
    out = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that module ``name`` (in file ``path``) imports."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def add(target: str) -> None:
        # the longest prefix of ``target`` that is one of the package's modules
        parts = target.split(".")
        while parts and ".".join(parts) not in modules:
            parts.pop()
        if parts:
            found.add(".".join(parts))

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            for alias in node.names:
                sub = f"{stem}.{alias.name}"
                add(sub if sub in modules else stem)
    found.discard(name)
    return found


def _graph(known: bool = False) -> dict[str, set[str]]:
    """The import graph; ``known`` keeps the `KNOWN_CIRCLE_EDGES`."""
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    if not known:
        for a, b in KNOWN_CIRCLE_EDGES:
            graph.get(a, set()).discard(b)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a list of nodes, first repeated last) per strongly connected component."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)

    out = []
    for comp in components:
        start = min(comp)
        # shortest path from start back to start inside the component (breadth first)
        prev: dict[str, str] = {}
        frontier = [start]
        while frontier and start not in prev:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & comp):
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
            frontier = nxt
        path = [start]
        v = prev[start]
        while v != start:
            path.append(v)
            v = prev[v]
        out.append([start, *reversed(path[1:]), start])
    return out


def _collapsed(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph between subpackages: ``quadfront.bench.paper`` -> ``quadfront.bench``."""

    def node(m: str) -> str:
        parts = m.split(".")
        if len(parts) > 2 or (SRC / Path(*parts)).is_dir():
            return ".".join(parts[:2])
        return m

    out: dict[str, set[str]] = {}
    for m, targets in graph.items():
        if m == PACKAGE:
            continue  # the package's __init__ re-exports; it is imported by nobody inside
        out.setdefault(node(m), set()).update(node(t) for t in targets if t != PACKAGE)
    for m, targets in out.items():
        targets.discard(m)
    return out


def test_the_graph_sees_relative_absolute_and_function_level_imports() -> None:
    graph = _graph(known=True)
    assert "quadfront.topology" in graph["quadfront.quality"]          # from .topology import
    assert "quadfront.domain" in graph["quadfront.bench.suites"]       # from quadfront.domain
    assert "quadfront.meshing" in graph["quadfront.bench.runner"]      # inside a function
    assert "quadfront.engine.front" in graph["quadfront.learn.replay"]  # from ..engine import front


def test_no_import_circle_between_modules() -> None:
    cycles = _cycles(_graph())
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_import_circle_between_subpackages() -> None:
    cycles = _cycles(_collapsed(_graph()))
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_cycle_finder_names_the_circle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_source_file_over_600_lines() -> None:
    big = {str(p.relative_to(SRC / PACKAGE)): n for p in sorted((SRC / PACKAGE).rglob("*.py"))
           if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not big, f"files over {MAX_LINES} lines: {big}"
