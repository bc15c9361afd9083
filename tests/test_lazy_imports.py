"""Every import of a funnel_mj module names a module and a name that exist, lazy imports included.

An import inside a function runs only when that function does (``funnel-mj bench --sweep``, for
example, takes minutes), so a renamed module would otherwise surface only in front of a user.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "funnel_mj"


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p): p for p in PKG.rglob("*.py")}


def _top_level_names(path: Path) -> set[str]:
    """Names a module binds at its top level (also inside top-level if/try blocks)."""
    names: set[str] = set()
    body = list(ast.parse(path.read_text(encoding="utf-8")).body)
    while body:
        node = body.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                names.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.If, ast.Try)):
            body += node.body + node.orelse + getattr(node, "finalbody", [])
            body += [s for h in getattr(node, "handlers", []) for s in h.body]
    return names


def _imports(mod: str, path: Path) -> list[tuple[int, str, str]]:
    """(line, imported module, imported name) of every ``from funnel_mj… import name``."""
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
        elif node.module and node.module.startswith("funnel_mj"):
            target = node.module
        else:
            continue
        out += [(node.lineno, target, a.name) for a in node.names]
    return out


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_every_import_resolves(mod):
    path = MODULES[mod]
    missing = []
    for line, target, name in _imports(mod, path):
        if target not in MODULES:
            missing.append(f"line {line}: no module {target}")
        elif f"{target}.{name}" not in MODULES and name not in _top_level_names(MODULES[target]):
            missing.append(f"line {line}: {target} defines no {name}")
    assert not missing, f"{path.relative_to(PKG.parent)}: {missing}"
