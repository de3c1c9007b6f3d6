"""The package's import graph has no cycle (read with ast, not by importing)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "planner"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the planner modules it imports (at any depth of its code, functions too)."""
    modules = {module_name(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for imported in targets:
                found = imported
                while found and found not in modules:
                    found = found.rpartition(".")[0]
                if found and found != name and not name.startswith(found + "."):
                    deps.add(found)
        graph[name] = deps
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                state[node] = 2
            elif state.get(child) == 1:
                return path[path.index(child) :] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph[child]))))
    return None


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_the_graph_sees_function_level_and_relative_imports() -> None:
    graph = import_graph()
    assert "planner.hand.squeeze" in graph["planner.pipeline.portfolio"]  # inside a function
    assert graph["planner.hand.squeeze"] >= {"planner.hand.squeeze.simulation"}


def test_planner_has_no_import_cycle() -> None:
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle or [])


def test_both_placements_are_one_interface() -> None:
    """`planner.hand.placement.method` gives each method's `place_hand`, with the
    interface's parameters, and refuses an unknown name in one line."""
    import inspect

    from planner.exceptions import InvalidInputError
    from planner.hand import placement
    from planner.hand.placement import approach, linkwise

    assert placement.method("approach") is approach.place_hand
    assert placement.method("linkwise") is linkwise.place_hand
    for name in placement.METHODS:
        params = inspect.signature(placement.method(name)).parameters
        assert list(params)[:3] == ["mesh", "prototype", "synthesis"]
        for keyword in ("friction", "validate"):
            assert params[keyword].kind is inspect.Parameter.KEYWORD_ONLY
            assert params[keyword].default is None
    try:
        placement.method("ik")
    except InvalidInputError as exc:
        assert "approach" in str(exc) and "\n" not in str(exc)
    else:
        raise AssertionError("an unknown placement method was accepted")


def test_public_names_resolve_to_their_modules() -> None:
    """Every name of `planner.__all__` is importable from `planner` and is the object
    its defining module has (the names load lazily, PEP 562)."""
    import importlib

    import planner

    lazy = planner._LAZY
    assert set(planner.__all__) - set(lazy) == {
        "InvalidInputError", "MeshError", "ModelError", "PlannerError", "PrototypeError"
    }  # fmt: skip
    for name in planner.__all__:
        value = getattr(planner, name)
        if name in lazy:
            assert value is getattr(importlib.import_module(lazy[name]), name)
    assert set(planner.__all__) <= set(dir(planner))


def test_the_command_line_starts_without_the_numeric_stack() -> None:
    """`import planner.cli` (every `grasp` command, `grasp --help`) loads none of numpy,
    scipy, trimesh or mujoco: a subcommand imports what it needs when it runs."""
    import subprocess
    import sys

    code = (
        "import sys, planner.cli; "
        "print(' '.join(m for m in ('numpy', 'scipy', 'trimesh', 'mujoco') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
