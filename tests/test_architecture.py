"""The house rules of app/ that a reader relies on (issue 11): no import circle among its
modules, function-local imports included; no module over 500 lines; no function over 80."""
import ast

from import_graph import cycle, graph, imports, modules

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def test_the_cycle_finder_finds_a_circle():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle_in_app():
    mods = modules()
    assert imports(mods["app"], "app", mods) == set()
    found = cycle(graph())
    assert found is None, "import circle: " + " -> ".join(found)


def test_rooms_stay_small():
    too_big = []
    for name, path in sorted(modules().items()):
        src = path.read_text(encoding="utf-8")
        lines = src.count("\n")
        if lines > MAX_MODULE_LINES:
            too_big.append(f"{name}: {lines} lines")
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    too_big.append(f"{name}.{node.name} (line {node.lineno}): {length} lines")
    assert not too_big, "over the limits: " + "; ".join(too_big)
