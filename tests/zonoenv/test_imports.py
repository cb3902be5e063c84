"""The import graph of zonoenv: no cycle, no controllers import, any module importable first.

The graph is read from the source with ``ast``: an edge for every import that
runs (at module level or inside a function; not those under ``if
TYPE_CHECKING:``). ``from zonoenv.a import b`` names module ``zonoenv.a.b`` when
that is a module, else ``zonoenv.a``; a package's ``__init__`` is not an edge of
its submodules' imports (Python has it in ``sys.modules`` before them).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "zonoenv"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node but those under ``if TYPE_CHECKING:`` (never imported at run time)."""
    out: list[ast.AST] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo.extend(node.orelse)
            continue
        out.append(node)
        todo.extend(ast.iter_child_nodes(node))
    return out


def _imports(path: Path) -> set[str]:
    """The ``zonoenv`` and ``controllers`` modules that ``path`` imports at run time."""
    out: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in MODULES else node.module)
    return {m for m in out if m.split(".")[0] in ("zonoenv", "controllers")}


def test_no_import_cycle() -> None:
    graph = {m: _imports(p) & set(MODULES) for m, p in MODULES.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if n == m:
                continue
            if state.get(n) == 1:
                cycle = [*path[path.index(n) :], n] if n in path else [m, n]
                pytest.fail(f"import cycle: {' -> '.join(cycle)}")
            if n not in state:
                visit(n, [*path, n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_zonoenv_never_imports_controllers_but_in_the_cli() -> None:
    offenders = {
        m: sorted(i for i in _imports(p) if i.startswith("controllers"))
        for m, p in MODULES.items()
        if m != "zonoenv.cli"
    }
    assert {m: i for m, i in offenders.items() if i} == {}


def test_the_scenario_generators_import_only_the_model() -> None:
    """The old cycle: zonoenv.scenario imported zonoenv.scenarios, which imported it back."""
    for m, p in MODULES.items():
        if m.startswith("zonoenv.scenarios"):
            assert "zonoenv.scenario" not in _imports(p), m
            assert "zonoenv.scenario.catalog" not in _imports(p), m


@pytest.mark.parametrize(
    "module",
    [
        "zonoenv.scenarios",
        "zonoenv.scenarios.families",
        "zonoenv.scenario.model",
        "zonoenv.scenario.validate",
        "zonoenv.sim",
        "zonoenv.sim.collision",
        "zonoenv.vector_state",
    ],
)
def test_each_module_imports_first_in_a_fresh_interpreter(module: str) -> None:
    code = f"import {module}; import zonoenv; zonoenv.scenario.load('random:n_robots=3,seed=1')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
