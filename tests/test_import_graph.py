"""The package's import graph, read from the source with ``ast``: no cycles between modules, and
the layers of DESIGN.md hold (the two frameworks never import each other nor the synthetic
world; nothing below the CLI imports it)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "arlight"

# layer -> layers it must never import
FORBIDDEN = {
    "core": ("capture", "world", "nei", "dnfi", "net", "eval", "cli"),
    "capture": ("world", "nei", "dnfi", "net", "eval", "cli"),
    "world": ("nei", "dnfi", "net", "eval", "cli"),
    "nei": ("world", "dnfi", "net", "eval", "cli"),
    "dnfi": ("world", "nei", "eval", "cli"),
    "net": ("world", "nei", "eval", "cli"),
    "eval": ("cli",),
}


def module_name(path: Path) -> str:
    parts = ("arlight", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, modules: set[str]) -> set[str]:
    """The arlight modules ``path`` imports (at any depth in the file, TYPE_CHECKING included):
    ``from a.b import c`` counts as ``a.b.c`` where that is a module, ``a.b`` otherwise."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("arlight")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("arlight"):
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                found.add(child if child in modules else node.module)
    return found & modules


def import_graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    # a package's __init__ is imported with any of its modules; it must not matter for cycles
    return {name: {m for m in imported_modules(path, set(files)) if not name.startswith(m + ".")}
            for name, path in files.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first == last), or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_the_package_has_no_import_cycle():
    graph = import_graph()
    assert len(graph) > 50, "the source tree was not found"
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layers_import_only_downward(layer):
    def layer_of(module: str) -> str:
        return (module.split(".") + [""])[1]

    bad = sorted(f"{name} imports {target}" for name, targets in import_graph().items()
                 if layer_of(name) == layer for target in targets if layer_of(target) in FORBIDDEN[layer])
    assert not bad, "\n".join(bad)
