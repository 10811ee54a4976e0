"""No compute shader's result depends on the order its invocations run in. llvmpipe runs a work
group's invocations in a fixed order, a SIMD chunk at a time up to each barrier(), so a shared-
memory read of a value another invocation writes without a barrier between them still sees it
whenever the writer happens to run first; and it hands work groups to its threads in one order.
NVIDIA's warps and work groups run in any order, so there the same race, or a result that depends
on which group's atomics come first, shows as wrong or flickering pixels and captures that are
not byte-identical.

So every compute shader runs a second time with its invocations renumbered, the order llvmpipe
runs them in turned around: each built-in ID is replaced in the final source (app/gpu/programs.py)
by its mirror image, gl_LocalInvocationID by gl_WorkGroupSize - 1 - gl_LocalInvocationID (with
gl_LocalInvocationIndex and gl_GlobalInvocationID to match), or gl_WorkGroupID by
gl_NumWorkGroups - 1 - gl_WorkGroupID. A shader free of races and of order-dependent results
computes the same under any numbering; each frame variant of test_frame_hazards.py must give
the same bytes (image, frame resources, debug views, two frames) under both mirrors as without.
The first test shows the check catching a race that llvmpipe hides."""
from __future__ import annotations

import re

import moderngl
import numpy as np
import pytest

from app.gpu import programs
from frame_bytes import differences, frame_bytes, random_walk_bytes
from shader_checks import patch_expand
from test_frame_hazards import VARIANTS

MIRRORS = {
    "local": ("#define PSMLAB_LOCAL_ID (gl_WorkGroupSize - uvec3(1u) - gl_LocalInvocationID)\n"
              "#define PSMLAB_LOCAL_INDEX (gl_WorkGroupSize.x * gl_WorkGroupSize.y * gl_WorkGroupSize.z - 1u"
              " - gl_LocalInvocationIndex)\n"
              "#define PSMLAB_GROUP_ID gl_WorkGroupID\n"),
    "groups": ("#define PSMLAB_LOCAL_ID gl_LocalInvocationID\n"
               "#define PSMLAB_LOCAL_INDEX gl_LocalInvocationIndex\n"
               "#define PSMLAB_GROUP_ID (gl_NumWorkGroups - uvec3(1u) - gl_WorkGroupID)\n"),
}
_BUILTIN = re.compile(r"\b(gl_LocalInvocationIndex|gl_LocalInvocationID|gl_GlobalInvocationID|gl_WorkGroupID)\b")
_RENAMED = {"gl_LocalInvocationIndex": "PSMLAB_LOCAL_INDEX", "gl_LocalInvocationID": "PSMLAB_LOCAL_ID",
            "gl_WorkGroupID": "PSMLAB_GROUP_ID",
            "gl_GlobalInvocationID": "(PSMLAB_GROUP_ID * gl_WorkGroupSize + PSMLAB_LOCAL_ID)"}


def mirrored(text: str, mirror: str) -> str:
    """A compute shader's final source with its invocation IDs mirrored; other stages unchanged."""
    if "local_size_x" not in text:
        return text
    version, body = text.split("\n", 1)
    return f"{version}\n{MIRRORS[mirror]}{_BUILTIN.sub(lambda m: _RENAMED[m.group(1)], body)}"


@pytest.fixture
def mirror(monkeypatch):
    """Set ``mirror.name`` ('local', 'groups' or None); programs built from then on use it."""
    class Mirror:
        name = None
        sources = 0  # compute sources mirrored

    state = Mirror()

    def mirrored_source(src: programs.Source) -> programs.Source:
        if state.name is None or "local_size_x" not in src.text:
            return src
        state.sources += 1
        added = MIRRORS[state.name].count("\n")
        return programs.Source(mirrored(src.text, state.name), src.origin[:1] + [("<mirror>", 0)] * added + src.origin[1:],
                               src.files)

    patch_expand(monkeypatch, mirrored_source)
    return state


RACE = """#version 450 core
layout(local_size_x = 64) in;
layout(std430, binding = 0) buffer Out { uint result[]; };
shared uint s[64];
void main() {
    uint t = gl_LocalInvocationIndex;
    s[t] = t + 1u;
    %s
    result[t] = s[t == 0u ? 63u : t - 1u];  // the neighbour's value: a race without the barrier
}"""


@pytest.mark.parametrize("sync, racy", [("", True), ("barrier();", False)])
def test_the_mirror_shows_a_race_llvmpipe_hides(ctx, sync, racy):
    results = {}
    for name in (None, "local"):
        source = RACE % sync
        program = ctx.compute_shader(mirrored(source, name) if name else source)
        out = ctx.buffer(reserve=64 * 4)
        out.bind_to_storage_buffer(0)
        program.run(1)
        ctx.memory_barrier(moderngl.BUFFER_UPDATE_BARRIER_BIT)
        results[name] = np.frombuffer(out.read(), np.uint32).copy()
        out.release()
        program.release()
    expected = np.roll(np.arange(1, 65, dtype=np.uint32), 1)  # thread t sees t - 1's value, t
    if racy:  # some invocation read its neighbour's slot before the neighbour wrote it, in one order
        assert results[None].tobytes() != results["local"].tobytes()
    else:
        assert np.array_equal(results[None], expected) and np.array_equal(results["local"], expected)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_frame_depends_on_the_order_invocations_run_in(ctx, default_scene, mirror, variant):
    plain = frame_bytes(ctx, default_scene, variant)
    for name in MIRRORS:
        mirror.name, before = name, mirror.sources
        other = frame_bytes(ctx, default_scene, variant)
        assert mirror.sources > before  # compute shaders were built mirrored
        assert differences(plain, other) == [], f"differs with the {name} IDs mirrored"


def test_no_frame_of_a_random_walk_through_the_settings_depends_on_invocation_order(ctx, default_scene, mirror):
    plain = random_walk_bytes(ctx, default_scene, seed=6)
    for name in MIRRORS:
        mirror.name = name
        assert differences(plain, random_walk_bytes(ctx, default_scene, seed=6)) == [], f"the {name} IDs mirrored"
