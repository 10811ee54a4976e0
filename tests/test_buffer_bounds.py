"""No shader reads or writes past the end of a buffer. GL leaves an out-of-bounds storage-buffer
access undefined; llvmpipe checks every access against the bound range (a load past it returns
0, a store is dropped), so such a bug never shows here, while NVIDIA's driver without a robust
context writes into whatever memory follows: another buffer, at random.

So every buffer the frame makes gets a guard region behind it: 4 KiB more are allocated and
filled with a canary byte, while the buffer keeps its size for psmlab (``Buffer.size``,
``read()``, ``orphan()``) and binds whole, guard included, as it would be bound anyway. A store
past the end then lands in the guard, which is checked when the buffer is released; a load past
the end reads the canary, which differs between two runs (0xab, then 0x5c), so each frame
variant of test_frame_hazards.py must give the same bytes (image, resources, debug views)
under both. Two tests show the guard catching a store and a load one element past the end."""
from __future__ import annotations

import weakref

import moderngl
import numpy as np
import pytest

from frame_bytes import differences, frame_bytes, random_walk_bytes
from test_frame_hazards import VARIANTS

GUARD = 4096


@pytest.fixture
def guard(monkeypatch):
    """Buffers made from here on have a guard; ``guard.canary`` sets its byte, ``guard.broken``
    lists (logical size, first overwritten guard byte) of every buffer released with its guard
    overwritten."""
    make, size, read, orphan, release = (moderngl.Context.buffer, moderngl.Buffer.size.fget, moderngl.Buffer.read,
                                         moderngl.Buffer.orphan, moderngl.Buffer.release)
    logical = weakref.WeakKeyDictionary()

    class Guard:
        canary = 0xAB
        broken: list = []
        made = 0
        checked = 0  # guards checked at release

        def fill(self, buf, at: int) -> None:
            buf.write(bytes([self.canary]) * GUARD, offset=at)

    state = Guard()

    def guarded_buffer(ctx, data=None, *, reserve=0, dynamic=False):
        n = (data.nbytes if isinstance(data, np.ndarray) else memoryview(data).nbytes) if data is not None else int(reserve)
        buf = make(ctx, reserve=n + GUARD, dynamic=dynamic)
        if data is not None and n:
            buf.write(data)
        state.fill(buf, n)
        logical[buf] = n
        state.made += 1
        return buf

    def guarded_read(buf, size=-1, offset=0):
        if size < 0 and buf in logical:
            size = logical[buf] - offset
        return read(buf, size, offset)

    def guarded_orphan(buf, size=-1):
        if buf not in logical:
            return orphan(buf, size)
        n = logical[buf] if size < 0 else size
        orphan(buf, n + GUARD)
        logical[buf] = n
        state.fill(buf, n)

    def checked_release(buf):
        if buf in logical and not isinstance(buf.mglo, moderngl.InvalidObject):
            tail = np.frombuffer(read(buf, GUARD, logical[buf]), np.uint8)
            over = np.nonzero(tail != state.canary)[0]
            state.checked += 1
            if over.size:
                state.broken.append((logical[buf], int(over[0])))
        release(buf)

    monkeypatch.setattr(moderngl.Context, "buffer", guarded_buffer)
    monkeypatch.setattr(moderngl.Buffer, "size", property(lambda buf: logical.get(buf, size(buf))))
    monkeypatch.setattr(moderngl.Buffer, "read", guarded_read)
    monkeypatch.setattr(moderngl.Buffer, "orphan", guarded_orphan)
    monkeypatch.setattr(moderngl.Buffer, "release", checked_release)
    return state


PAST_THE_END = """#version 450 core
layout(local_size_x = 17) in;
layout(std430, binding = 0) buffer Data { uint v[]; };
layout(std430, binding = 1) writeonly buffer Out { uint o[]; };
void main() {
    uint i = gl_LocalInvocationIndex;  // 17 invocations over 16 elements
    %s
}"""


def _run(ctx, body: str) -> bytes:
    program = ctx.compute_shader(PAST_THE_END % body)
    data, out = ctx.buffer(np.arange(16, dtype=np.uint32)), ctx.buffer(reserve=17 * 4 + 64)
    data.bind_to_storage_buffer(0)
    out.bind_to_storage_buffer(1)
    program.run(1)
    ctx.memory_barrier(moderngl.BUFFER_UPDATE_BARRIER_BIT)
    result = out.read()
    assert data.size == 64 and len(data.read()) == 64  # the guard is psmlab's blind spot
    data.release()
    out.release()
    program.release()
    return result


def test_the_guard_catches_a_store_past_the_end(ctx, guard):
    _run(ctx, "v[i] = 7u;")
    assert guard.broken == [(64, 0)]  # the 17th element, the guard's first bytes
    guard.broken.clear()
    _run(ctx, "if (i < 16u) v[i] = 7u;")
    assert guard.broken == []


def test_the_guard_shows_a_load_past_the_end(ctx, guard):
    seen = []
    for canary in (0xAB, 0x5C):
        guard.canary = canary
        seen.append(_run(ctx, "o[i] = v[i];"))
    assert seen[0] != seen[1]
    assert guard.broken == []


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_no_frame_reads_or_writes_past_the_end_of_a_buffer(ctx, default_scene, guard, variant):
    runs = []
    for canary in (0xAB, 0x5C):
        guard.canary, made = canary, guard.made
        runs.append(frame_bytes(ctx, default_scene, variant))
        assert guard.made > made  # the frame's buffers were guarded
    assert guard.checked >= guard.made // 2  # the renderer released its buffers, their guards checked
    assert guard.broken == [], "a store past the end of a buffer"
    assert differences(*runs) == [], "a load past the end of a buffer"


def test_no_frame_of_a_random_walk_through_the_settings_reads_or_writes_past_a_buffer(ctx, default_scene, guard):
    runs = []
    for canary in (0xAB, 0x5C):
        guard.canary = canary
        runs.append(random_walk_bytes(ctx, default_scene, seed=5))
    assert guard.broken == [], "a store past the end of a buffer"
    assert differences(*runs) == [], "a load past the end of a buffer"
