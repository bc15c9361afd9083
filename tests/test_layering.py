"""Import graph of the package (ast, every import statement, lazy and type-only ones included).

The subpackages form layers, each importing only those below it: no two subpackages import each
other and none is on an import cycle. Module pairs inside a subpackage that import each other are
listed below with the import that closes them; the test fails on any other.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "funnel_mj"

# bottom to top; a subpackage imports only from the layers below its own (top-level modules such as
# errors and _checks sit under every layer and are left out)
LAYERS = (
    {"controllers", "plants"},  # the maths: laws, references, boundaries; the plant models
    {"engine"},  # the compiled closed loop, its Setup and Traces
    {"modelbased"},  # what designs from the plant model: computed torque, tuning, bounds
    {"scenario"},  # TOML schema and the factory: scenario -> Setup
    {"outputs"},  # RunResult and metrics, run folders, Parquet, recordings, reports
    {"runner"},  # simulate, start-up, the dm_env
    {"sweeps"},
    {"analysis", "benchmark", "bench"},
    {"cli", "api"},
)
# modules that import each other (none)
KNOWN_MODULE_PAIRS: set[tuple[str, str]] = set()


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> dict[str, set[str]]:
    """Module -> the funnel_mj modules (or packages) it imports."""
    mods = {_module(p): p for p in PKG.rglob("*.py")}
    out: dict[str, set[str]] = {}
    for mod, path in mods.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        targets = out.setdefault(mod, set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names if a.name.startswith("funnel_mj"))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join([*up, *([node.module] if node.module else [])])
                else:
                    base = node.module or ""
                if not base.startswith("funnel_mj"):
                    continue
                for a in node.names:  # ``from . import x``: the submodule x, if there is one
                    sub = f"{base}.{a.name}"
                    targets.add(sub if sub in mods else base)
        targets.discard(mod)
    return out


def _short(mod: str) -> str:
    return mod.partition(".")[2] or mod


def _subpackage(mod: str) -> str:
    return _short(mod).split(".")[0]


def _package_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for mod, targets in _imports().items():
        for t in targets:
            a, b = _subpackage(mod), _subpackage(t)
            if a != b:
                graph.setdefault(a, set()).add(b)
    return graph


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_no_two_subpackages_import_each_other() -> None:
    g = _package_graph()
    pairs = {(a, b) for a in g for b in g[a] if a < b and a in g.get(b, ())}
    assert pairs == set()


def test_no_subpackage_on_an_import_cycle() -> None:
    g = _package_graph()
    on_cycle = {p for p in g if p in _reachable(g, p)}
    assert on_cycle == set()
    assert "engine" in g["scenario"] and "scenario" in g["runner"]  # the graph is read


def test_each_subpackage_imports_only_the_layers_below_it() -> None:
    layer = {p: i for i, names in enumerate(LAYERS) for p in names}
    imp = _imports()
    upward = sorted(
        f"{_short(a)} -> {_short(b)}"
        for a in imp
        for b in imp[a]
        if _subpackage(a) in layer
        and _subpackage(b) in layer
        and _subpackage(a) != _subpackage(b)
        and layer[_subpackage(b)] >= layer[_subpackage(a)]
    )
    assert upward == []


def test_every_subpackage_has_a_layer() -> None:
    subpackages = {p.parent.name for p in PKG.glob("*/__init__.py")}
    assert subpackages - {p for names in LAYERS for p in names} == set()


def test_no_new_pair_of_modules_imports_each_other() -> None:
    imp = _imports()
    pairs = {(_short(a), _short(b)) for a in imp for b in imp[a] if a < b and a in imp.get(b, ())}
    assert pairs - KNOWN_MODULE_PAIRS == set()
