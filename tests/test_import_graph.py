"""The Python package's modules import each other without a cycle (docs/design.md draws the
graph): every import counts, at module level or inside a function, since a lazy import is
still a dependency. The facade ``intrimorph/__init__.py`` imports nearly every module and is
left out; a module importing the facade itself (``from . import x``) is a cycle through it."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "python" / "intrimorph"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``path`` imports (relative or absolute)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from pkg import sub`` imports the submodule; ``from pkg import name`` the
            # module that defines the name.
            submodules = [f"{target}.{alias.name}" for alias in node.names]
            named = [m for m in submodules if m in known]
            candidates = named if len(named) == len(submodules) else [target, *named]
        elif isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        else:
            continue
        found.update(c for c in candidates if c in known)
    found.discard(name)
    return found


def test_the_package_has_no_import_cycle() -> None:
    paths = sorted(PACKAGE.rglob("*.py"))
    known = {module_name(p) for p in paths} | {"intrimorph._core"}
    graph = {module_name(p): imported_modules(p, known) for p in paths}
    graph["intrimorph._core"] = set()  # the native module imports nothing of the package
    facade = "intrimorph"
    cycle: list[str] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(node: str, path: list[str]) -> bool:
        state[node] = 1
        for child in sorted(graph[node]):
            if child == facade and node != facade:
                cycle[:] = [*path, child]
                return True
            if state.get(child) == 1:
                cycle[:] = [*path[path.index(child) :], child]
                return True
            if child not in state and visit(child, [*path, child]):
                return True
        state[node] = 2
        return False

    for start in sorted(graph):
        if start != facade and start not in state and visit(start, [start]):
            break
    assert not cycle, " -> ".join(cycle)
    # The check sees imports at all: the CLI reads the morph module, the facade everything.
    assert "intrimorph.morph" in graph["intrimorph.cli.morph"]
