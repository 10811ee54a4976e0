"""The shape of app/bench: no import circle among its modules (function-local imports
included), no function-local import of a project module, and each module imports on its own."""
from __future__ import annotations

import ast
import os
import subprocess
import sys

from app import ROOT

PACKAGE = ROOT / "app" / "bench"
MODULES = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__")


def _imported(tree: ast.AST) -> list[tuple[ast.AST, str]]:
    """(node, module) for every import statement anywhere in ``tree``; ``from pkg import name``
    also yields ``pkg.name`` (it may be a module)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node, node.module))
            out += [(node, f"{node.module}.{a.name}") for a in node.names]
    return out


def _graph() -> dict[str, set[str]]:
    """{module: the app.bench modules it imports}."""
    graph = {}
    for name in MODULES + ["__init__"]:
        tree = ast.parse((PACKAGE / f"{name}.py").read_text(encoding="utf-8"))
        deps = {m.removeprefix("app.bench.") for _, m in _imported(tree) if m.startswith("app.bench.")}
        graph[name] = {d for d in deps if d in MODULES}
        if any(m == "app.bench" for _, m in _imported(tree)):
            graph[name].add("__init__")
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as a path (first == last), or None."""
    state, path = {}, []

    def visit(node):
        state[node] = "open"
        path.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                return path[path.index(dep):] + [dep]
            if dep not in state:
                found = visit(dep)
                if found:
                    return found
        path.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_no_import_circle_in_app_bench():
    graph = _graph()
    assert set(graph) >= {"configs", "measure", "run", "report", "plots", "talk", "targets", "probes"}
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))
    assert graph["configs"] <= {"talk"}  # the sweeps read only the talk's figures
    assert not graph["__init__"]


def test_no_function_local_import_of_a_project_module():
    local = []
    for name in MODULES:
        path = PACKAGE / f"{name}.py"
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                local += [f"{path.name}:{node.lineno} {m}" for node, m in _imported(fn)
                          if m == "app" or m.startswith("app.")]
    assert not local, local


def test_each_module_imports_on_its_own():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = {name: subprocess.Popen([sys.executable, "-c", f"import app.bench.{name}"], cwd=ROOT, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in MODULES}
    failed = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=120)
        if proc.returncode:
            failed[name] = err.strip().splitlines()[-1:]
    assert not failed, failed
