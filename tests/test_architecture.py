"""The package's import graph: no cycles, and the layers of docs/architecture.md respected.

Every ``import`` and ``from ... import`` in the package counts, at module level or inside a
function alike (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[1] / "correlate"

#: Layers, lowest first: a module may import its own layer and the layers below, never above.
LAYERS = [
    {"errors", "constants", "units", "data", "textable", "synthetic", "published"},
    {"io", "reduce"},
    {"sim", "metrics"},
    {"calibrate"},
    {"diagnose", "discover"},
    {"campaign", "priors", "study"},
    {"sweep", "plots", "report", "api"},
    {"app", "commands", "cli"},
]


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _resolve(current: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = current.split(".") if is_package else current.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> nx.DiGraph:
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, path.name == "__init__.py", node)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.append(sub if sub in mods else base)
            for t in targets:
                if t in mods and t != name:
                    g.add_edge(name, t)
    return g


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "correlate"


def test_the_import_graph_has_no_cycles():
    g = import_graph()
    # a package's __init__ re-exporting its modules is not a cycle of logic: collapse each
    # subpackage to one node and look for cycles between subpackages, then within each
    tops = nx.DiGraph()
    for a, b in g.edges:
        if _top(a) != _top(b):
            tops.add_edge(_top(a), _top(b))
    assert list(nx.simple_cycles(tops)) == []
    inner = g.subgraph([n for n in g if not n.endswith("__init__")]).copy()
    inits = {m for m, p in _modules().items() if p.name == "__init__.py"}
    inner.remove_nodes_from(inits)
    assert list(nx.simple_cycles(inner)) == []


def test_layers_point_down():
    level = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    g = import_graph()
    tops = {_top(n) for n in g} - {"correlate"}
    assert tops <= set(level), f"modules without a layer in LAYERS: {sorted(tops - set(level))}"
    upward = sorted(
        (a, b) for a, b in g.edges if _top(a) in level and _top(b) in level and level[_top(a)] < level[_top(b)]
    )
    assert upward == []
