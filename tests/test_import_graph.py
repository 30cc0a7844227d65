"""No import circle anywhere in the package, and every module imports.

The graph is built from the source with ``ast``: an edge for every import of a softbody
module anywhere in a module (at the top or inside a function, since a lazy import still
ties two modules together). ``from pkg import name`` is an edge to ``pkg.name`` when that
is a module (native extensions included), else to ``pkg``.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest
import softbody

ROOT = Path(softbody.__file__).parent
OPTIONAL = (
    "PySide6",
    "pyqtgraph",
    "OpenGL",
    "moderngl",
    "matplotlib",
    "cupy",
    "imageio",
    "PIL",
    "pandas",
    "pyarrow",
    "distributed",
    "tqdm",
    "anywidget",
    "mpi4py",
)


def modules() -> dict[str, Path | None]:
    """Every module of the package: dotted name -> source (None for a native extension)."""
    found: dict[str, Path | None] = {}
    for path in ROOT.rglob("*"):
        if path.suffix not in (".py", ".so", ".pyd", ".pyi") or "__pycache__" in path.parts:
            continue
        parts = [ROOT.name, *path.relative_to(ROOT).parts]
        parts[-1] = parts[-1].split(".")[0]
        if parts[-1] == "__init__":
            parts.pop()
        name = ".".join(parts)
        if path.suffix == ".py" or name not in found:
            found[name] = path if path.suffix == ".py" else None
    return found


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        edges: set[str] = set()
        if path is not None:
            package = name if path.name == "__init__.py" else name.rpartition(".")[0]
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    edges |= {a.name for a in node.names}
                elif isinstance(node, ast.ImportFrom):
                    base = node.module or ""
                    if node.level:
                        up = package.split(".")[: len(package.split(".")) - node.level + 1]
                        base = ".".join(up + ([node.module] if node.module else []))
                    edges |= {
                        f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                        for a in node.names
                    }
        graph[name] = {e for e in edges if e in mods and e != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every back edge of a depth-first search, as the circle it closes."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                found.append(path[path.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def test_the_graph_sees_relative_lazy_and_native_imports():
    graph = import_graph()
    assert "softbody.bench.sweeps" in graph["softbody.bench.cli"]  # lazy, inside a function
    assert "softbody.config" in graph["softbody.backends"]  # from ..config import Config
    assert "softbody._core" in graph["softbody.backends.cpu"]  # from .. import _core
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_in_the_package():
    assert cycles(import_graph()) == []


@pytest.mark.parametrize(
    "name", sorted(n for n, p in modules().items() if p and not n.endswith("__main__"))
)
def test_every_module_imports(name):  # __main__ modules run the command line: left out
    try:
        importlib.import_module(name)
    except ImportError as exc:  # an optional extra that is not installed here
        if not any(dep in str(exc) for dep in OPTIONAL):
            raise
        pytest.skip(f"{name}: {exc}")
