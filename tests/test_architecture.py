"""The package's layers stay one-way and acyclic (issue 17).

The layer and dependency contracts are import-linter's, declared in pyproject.toml
([tool.importlinter]); this test runs them, and checks with grimp (the graph library under
import-linter) that no two modules of the package import each other, directly or through others,
whether the import is at module top or inside a function.
"""

from __future__ import annotations

import sys
from pathlib import Path

import grimp

from helpers import ROOT, run


def test_import_linter_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    out = run([str(lint), "--config", str(ROOT / "pyproject.toml")], cwd=ROOT)
    assert "0 broken" in out


def _cycle(graph: grimp.ImportGraph, modules: set[str]) -> list[str] | None:
    """One import cycle among ``modules`` (depth-first search), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.find_modules_directly_imported_by(m) & modules):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(modules):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycles():
    graph = grimp.build_graph("generator")
    # Packages import their submodules to re-export them; a cycle through an __init__ is that
    # re-export, not a dependency between stages, so packages are left out of the search.
    packages = {m for m in graph.modules if graph.find_children(m)}
    modules = {m for m in graph.modules if m not in packages}
    assert _cycle(graph, modules) is None, " -> ".join(_cycle(graph, modules))


def test_cycle_search_finds_a_cycle():
    """The search itself works: a graph with a cycle yields it."""
    graph = grimp.ImportGraph()
    for m in ("a", "a.x", "a.y", "a.z"):
        graph.add_module(m)
    graph.add_import(importer="a.x", imported="a.y")
    graph.add_import(importer="a.y", imported="a.z")
    graph.add_import(importer="a.z", imported="a.x")
    assert _cycle(graph, {"a.x", "a.y", "a.z"}) == ["a.x", "a.y", "a.z", "a.x"]


LONG_FUNCTION = 80
"""Lines (signature and docstring included) above which a function must say why it is long."""


def _long_functions_without_reason(root: Path) -> list[str]:
    import ast

    missing = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            length = node.end_lineno - node.lineno + 1
            if length > LONG_FUNCTION and "Long because" not in (ast.get_docstring(node) or ""):
                missing.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({length})")
    return missing


def test_long_functions_state_why():
    """No function over LONG_FUNCTION lines without a "Long because" in its docstring
    (issue 24): a reader who finds a long function learns why it was not split."""
    missing = _long_functions_without_reason(ROOT / "generator")
    assert not missing, "\n".join(missing)


def test_long_function_check_finds_one(tmp_path):
    """The check itself works: an 85-line function is flagged until its docstring says why."""
    body = "\n".join(f"    x{i} = {i}" for i in range(82))
    (tmp_path / "m.py").write_text(f'def f():\n    """Short."""\n{body}\n', encoding="utf-8")
    assert _long_functions_without_reason(tmp_path) == ["m.py:1 f (84)"]
    (tmp_path / "m.py").write_text(
        f'def f():\n    """Long because it is a test."""\n{body}\n', encoding="utf-8"
    )
    assert _long_functions_without_reason(tmp_path) == []


def test_the_slow_tier_names_existing_tests():
    """Every module and test conftest's slow tier names exists (a renamed one would move back
    into make test's quick tier without a word)."""
    import ast

    from conftest import SLOW_MODULES, SLOW_TESTS

    here = Path(__file__).parent
    for module in SLOW_MODULES:
        assert (here / f"{module}.py").is_file(), module
    for name in SLOW_TESTS:
        file, func = name.split("::")
        tree = ast.parse((here / file).read_text())
        names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert func in names, name
