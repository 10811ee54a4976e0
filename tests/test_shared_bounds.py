"""No compute shader indexes a shared array outside it. GLSL leaves an out-of-range index of an
array undefined; where shared memory is concerned llvmpipe keeps each work group's shared
variables in one allocation of its own and NVIDIA lays them out in on-chip memory as its
compiler chooses, so an index one past the end of one shared array reads or overwrites another
variable there, or nothing, depending on the layout: a bug that need not show on llvmpipe.

So every index of a shared array in every compute program's final source is checked: each
``name[i]`` (each dimension of a multi-dimensional one) becomes
``name[psmlab_index(site, int(i), name.length())]``, which sets the site's bit in a storage
buffer (tests/shader_checks.py) when i is out of range and then clamps it. Each frame variant of
test_frame_hazards.py renders two frames with every debug view; no site may have set its bit.
The first test shows an index one past the end caught, and the same index in range not."""
from __future__ import annotations

import re

import pytest

from shader_checks import installed, run_checked, wrong_in_random_walk, wrong_in_variant
from test_frame_hazards import VARIANTS

_SHARED = re.compile(r"\bshared\s+\w+\s+(\w+)\s*\[")
CHECKED_INDEX = """int psmlab_index(int site, int i, int n) {
    psmlab_mark(site, i < 0 || i >= n);
    return clamp(i, 0, n - 1);
}
"""


def _closing(line: str, at: int) -> int | None:
    """Index of the ']' that closes the '[' at ``at``, or None (it closes on another line)."""
    depth = 0
    for k in range(at, len(line)):
        depth += {"[": 1, "]": -1}.get(line[k], 0)
        if depth == 0:
            return k
    return None


def _checked(line: str, site, text: str) -> str:
    names = sorted(set(_SHARED.findall(text)))
    if not names or re.search(r"\bshared\b", line):
        return line
    use = re.compile(r"\b(" + "|".join(names) + r")\s*\[")

    def rewrite(part: str) -> str:
        out, i = [], 0
        while (m := use.search(part, i)) is not None:
            out.append(part[i:m.end() - 1])
            j, dim = m.end() - 1, 0
            while j < len(part) and part[j] == "[":
                k = _closing(part, j)
                if k is None:
                    return part  # an index over two lines: left as it is
                length = m.group(1) + "[0]" * dim + ".length()"
                out.append(f"[psmlab_index({site()}, int({rewrite(part[j + 1:k])}), {length})]")
                j, dim = k + 1, dim + 1
            i = j
        return "".join(out) + part[i:]

    return rewrite(line)


@pytest.fixture
def shared_check(ctx, monkeypatch):
    with installed(ctx, monkeypatch, _checked, CHECKED_INDEX,
                   lambda text: "local_size_x" in text and bool(_SHARED.search(text))) as check:
        yield check


def test_the_check_catches_an_index_one_past_the_end(ctx, shared_check, tmp_path):
    out = ctx.buffer(reserve=64 * 4)
    found = {}
    for name, index in (("past", "t + 1u"), ("inside", "(t + 1u) % 64u")):
        found[name] = run_checked(
            ctx, shared_check, tmp_path, f"shared_{name}.comp",
            "layout(local_size_x = 64) in;\nshared uint s[64];\nshared uint s_pair[2][64];\n"
            "layout(std430, binding = 1) writeonly buffer Out { uint o[]; };\n"
            "void main() {\n    uint t = gl_LocalInvocationIndex;\n    s[t] = t; s_pair[1][t] = t;\n    barrier();\n"
            f"    o[t] = s[{index}] + s_pair[t % 2u][{index}];\n}}\n", (1,), lambda program: out.bind_to_storage_buffer(1))
    out.release()
    assert found["past"] == ["shaders/shared_past.comp:9"]
    assert found["inside"] == []


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_shared_array_indexed_outside_it(ctx, default_scene, shared_check, variant):
    assert wrong_in_variant(ctx, default_scene, shared_check, variant) == []


@pytest.mark.parametrize("seed", [3])
def test_no_shared_array_indexed_outside_it_on_a_random_walk_through_the_settings(ctx, default_scene, shared_check, seed):
    assert wrong_in_random_walk(ctx, default_scene, shared_check, seed) == []
