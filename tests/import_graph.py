"""The import graph of app/ (tests/test_architecture.py, tests/bench/test_bench_package.py):
every module, what it may import (function-local imports included), and a cycle finder."""
import ast
from pathlib import Path

import app

APP = Path(app.__file__).resolve().parent


def module_name(path: Path) -> str:
    parts = path.relative_to(APP.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in APP.rglob("*.py")}


def imports(path: Path, name: str, modules: dict) -> set[str]:
    """Project modules that importing ``name`` may import (anywhere in the file), and the
    packages above each (importing a.b.c runs a/__init__ and a/b/__init__)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    out = set()
    for target in found:
        parts = target.split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix in modules and prefix != name:
                out.add(prefix)
    return out


def cycle(graph: dict) -> list | None:
    """One import circle of ``graph``, or None."""
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == "open":
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = "done"
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def graph() -> dict[str, set[str]]:
    """{module: the project modules importing it may import}; the root package (imported by
    everything, importing nothing of the project) is left out."""
    mods = modules()
    return {n: imports(p, n, mods) - {"app"} for n, p in mods.items()}
