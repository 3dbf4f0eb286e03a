"""The packages' import structure, read from the source (AST): pi2_ros imports nothing from pi2_sim (tasks
reach it only through the pi2.tasks entry points), and neither package has an import circle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _module(path: Path) -> str:
    return ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, anywhere in the file (inside functions too)."""
    found: set[str] = set()
    package = _module(path).rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package, level - 1 packages up
                parts = package.split(".")
                base = ".".join([*parts[: len(parts) - node.level + 1], base]).strip(".")
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return found


def _graph(package: str) -> dict[str, set[str]]:
    files = sorted((REPO / package).rglob("*.py"))
    modules = {_module(p): p for p in files}
    return {m: {i for i in _imports(p) if i in modules and i != m} for m, p in modules.items()}


def test_pi2_ros_imports_nothing_from_pi2_sim():
    offenders = sorted((m, i) for p in (REPO / "pi2_ros").rglob("*.py")
                       for m in [_module(p)] for i in _imports(p) if i.split(".")[0] == "pi2_sim")
    assert not offenders, offenders


@pytest.mark.parametrize("package", [
    "pi2_ros",
    "pi2_sim",
])
def test_no_import_circle(package):
    graph = _graph(package)
    seen: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> None:
        seen[m] = 1
        for n in sorted(graph[m]):
            if seen.get(n) == 1:
                raise AssertionError(f"import circle: {' -> '.join([*path[path.index(n):], n])}")
            if n not in seen:
                visit(n, [*path, n])
        seen[m] = 2

    for m in sorted(graph):
        if m not in seen:
            visit(m, [m])
