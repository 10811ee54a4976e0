"""The shape of app/bench: its modules import one way, no function-local import of a project
module, and each module imports on its own."""
from __future__ import annotations

import ast
import os
import subprocess
import sys

from app import ROOT
from import_graph import graph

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


def test_app_bench_imports_one_way():
    """No circle anywhere in app/ is tests/test_architecture.py's; here, the bench's own shape."""
    bench = {n.removeprefix("app.bench."): {d.removeprefix("app.bench.") for d in deps if d.startswith("app.bench.")}
             for n, deps in graph().items() if n.startswith("app.bench.")}
    assert set(bench) >= {"configs", "measure", "run", "report", "plots", "talk", "targets", "probes"}
    assert bench["configs"] <= {"talk"}  # the sweeps read only the talk's figures
    assert not graph()["app.bench"]  # the package's __init__ imports nothing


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
