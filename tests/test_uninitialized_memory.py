"""No frame shows GL memory that nothing wrote. A buffer made with ``reserve=`` and a texture made
without data have undefined contents in GL; llvmpipe hands out zeroed memory, NVIDIA's driver
does not, so a pass that reads (or a readback that shows) texels no pass wrote looks right here
and shows garbage there. Every such resource is filled, as it is made, with one poison pattern
and then with another (bytes 0x00, then 0xff: NaN in every float format; depth 0.25, then 0.75),
and each frame variant of test_frame_hazards.py renders two frames under both: the image, every
named frame resource (what passes hand each other, and what readbacks and exports read) and
every debug view must be byte-identical. The first test shows the check catching a read of
unwritten memory."""
from __future__ import annotations

import moderngl
import numpy as np
import pytest

from frame_bytes import differences, frame_bytes, random_walk_bytes
from test_frame_hazards import VARIANTS

ITEM_BYTES = {"f1": 1, "u1": 1, "i1": 1, "f2": 2, "u2": 2, "i2": 2, "f4": 4, "u4": 4, "i4": 4}


@pytest.fixture
def poison(monkeypatch):
    """Set ``poison.byte``; from then on every resource made without data is filled with it."""
    made = {name: getattr(moderngl.Context, name) for name in ("buffer", "texture", "texture_array", "depth_texture")}

    class Poison:
        byte = 0

        def fill(self, n: int) -> bytes:
            return bytes([self.byte]) * n

    state = Poison()

    def buffer(ctx, data=None, *, reserve=0, dynamic=False):
        buf = made["buffer"](ctx, data, reserve=reserve, dynamic=dynamic)
        if data is None and reserve:
            buf.write(state.fill(buf.size))
        return buf

    def texture(ctx, size, components, data=None, **kw):
        tex = made["texture"](ctx, size, components, data, **kw)
        if data is None and not kw.get("samples"):
            tex.write(state.fill(size[0] * size[1] * components * ITEM_BYTES[kw.get("dtype", "f1")]))
        return tex

    def texture_array(ctx, size, components, data=None, **kw):
        tex = made["texture_array"](ctx, size, components, data, **kw)
        if data is None:
            tex.write(state.fill(size[0] * size[1] * size[2] * components * ITEM_BYTES[kw.get("dtype", "f1")]))
        return tex

    def depth_texture(ctx, size, data=None, **kw):
        tex = made["depth_texture"](ctx, size, data, **kw)
        if data is None and not kw.get("samples"):
            tex.write(np.full(size[0] * size[1], 0.75 if state.byte else 0.25, "f4").tobytes())
        return tex

    for name, fn in (("buffer", buffer), ("texture", texture), ("texture_array", texture_array),
                     ("depth_texture", depth_texture)):
        monkeypatch.setattr(moderngl.Context, name, fn)
    return state


def test_the_poison_shows_a_read_of_memory_nothing_wrote(ctx, poison):
    program = ctx.compute_shader("""#version 450 core
        layout(local_size_x = 4) in;
        layout(std430, binding = 0) buffer Src { float src[]; };
        layout(std430, binding = 1) buffer Dst { float dst[]; };
        void main() { dst[gl_LocalInvocationIndex] = src[gl_LocalInvocationIndex] + 1.0; }""")
    seen = []
    for byte in (0x00, 0xFF):
        poison.byte = byte
        src, dst = ctx.buffer(reserve=16), ctx.buffer(np.zeros(4, "f4").tobytes())
        src.bind_to_storage_buffer(0)
        dst.bind_to_storage_buffer(1)
        program.run(1)
        ctx.memory_barrier(moderngl.BUFFER_UPDATE_BARRIER_BIT)
        seen.append(dst.read())
        src.release()
        dst.release()
    program.release()
    assert seen[0] == np.ones(4, "f4").tobytes()
    assert seen[0] != seen[1]  # the unwritten source shows through


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_frame_shows_memory_nothing_wrote(ctx, default_scene, poison, variant):
    runs = []
    for byte in (0x00, 0xFF):
        poison.byte = byte
        runs.append(frame_bytes(ctx, default_scene, variant))
    assert differences(*runs) == []


def test_no_frame_of_a_random_walk_through_the_settings_shows_memory_nothing_wrote(ctx, default_scene, poison):
    runs = []
    for byte in (0x00, 0xFF):
        poison.byte = byte
        runs.append(random_walk_bytes(ctx, default_scene, seed=4))
    assert differences(*runs) == []
