"""GPU timing that never stalls the frame: a ring of GL_TIME_ELAPSED queries per scope.

Frame f writes ring slot f % RING of every scope it opens; that slot's previous result (from
frame f - RING) is read just before the slot is reused, when the GPU has long finished it.
``drain()`` (after ``ctx.finish()``) reads everything still pending, for captures and benches.

GL timer queries cannot nest, so scopes are flat: a pass with steps times its steps
("psm.clear", "psm.voxelize", ...) and its total is the sum of its steps.

Pipelined, a scope's time is where the GPU's timestamps fall, not what its commands cost alone:
work queued before the scope that is still running when it begins (a compute dispatch the next
draw overlaps, a barrier's drain) is counted in it, and the sum of the scopes is the frame's.
``serialize = True`` (the bench's "alone" times, as a GPU profiler's serialized mode) makes each
scope wait for the GPU to go idle (``ctx.finish()``) before it begins: each then times its own
commands, at the cost of the overlap between passes that a real frame has.

The frame itself is timed too, by two GL_TIMESTAMP queries (glQueryCounter) a frame, at
``begin_frame`` and ``end_frame``: the GPU's time from the first command of the frame to its
last, whatever ran between the scopes or the GPU idled for. It does not nest with the scopes'
TIME_ELAPSED queries (a timestamp is no begin/end query), so ``frame_stats`` holds the frame's
own GPU time with the scopes on, and ``untimed_ms`` says how much of it no scope holds (work
outside every scope, or the GPU waiting for the CPU): the gap a sum of the scopes would hide.

``GpuTimers(ctx, count_samples=True)`` (the bench's fill-rate frames) also counts, per scope,
the samples that passed the depth test and reached the framebuffer (GL_SAMPLES_PASSED in the
same query object as the timer): a raster step's fragments written or blended, 0 for compute.
Its rings come from a pool of their own, so the plain timers never carry the extra query.
"""
from __future__ import annotations

import ctypes
import time
import weakref
from collections import deque
from contextlib import nullcontext
from dataclasses import dataclass, field
from itertools import islice
from math import fsum

import moderngl

from app.gpu.glext import gl_function

RING = 4
HISTORY = 240  # frames kept for rolling statistics


@dataclass
class ScopeStats:
    name: str
    samples: deque = field(default_factory=lambda: deque(maxlen=HISTORY))
    last_frame: int = -1
    results_read: int = 0  # including invalid ones (llvmpipe reports 2^32-1 ns at times)
    counts: deque = field(default_factory=lambda: deque(maxlen=HISTORY))  # samples passed (count_samples)

    def add(self, ms: float, frame: int):
        self.samples.append(ms)
        self.last_frame = frame

    @property
    def last(self) -> float:
        return self.samples[-1] if self.samples else float("nan")

    def summary(self, window: int = 60) -> dict:
        # the newest ``window`` samples without copying the whole history, and plain-Python
        # statistics: numpy's per-call cost on 60 floats made the timing panel ~1.7 ms of CPU a
        # frame (32 scopes); math.fsum is exact, so the mean is the correctly rounded one
        n = min(window, len(self.samples))
        if n <= 0:
            return {"last": None, "mean": None, "min": None, "max": None, "n": 0}
        xs = list(islice(reversed(self.samples), n))
        return {"last": xs[0], "mean": fsum(xs) / n, "min": min(xs), "max": max(xs), "n": n}


class _Ring:
    def __init__(self, ctx, samples: bool = False):
        self.queries = [ctx.query(time=True, samples=samples) for _ in range(RING)]
        self.pending = [None] * RING  # frame index each slot holds a result for

    # moderngl 5.13 queries have no release(): rings are pooled per context and reused by
    # every GpuTimers on it, never freed, so neither reconfigured passes nor new renderers
    # grow the number of GL query objects.


class _Scope:
    """One timed block (a class, not a generator: it is opened many times a frame)."""

    __slots__ = ("timers", "name", "opened")

    def __init__(self, timers: "GpuTimers", name: str):
        self.timers, self.name, self.opened = timers, name, None

    def __enter__(self):
        self.opened = self.timers._open_scope(self.name)

    def __exit__(self, exc_type, exc, tb):
        ring, slot, q = self.opened
        try:
            q.__exit__(exc_type, exc, tb)
        finally:
            self.timers._open = None
        if exc_type is None:
            ring.pending[slot] = self.timers.frame
        return False


_NO_SCOPE = nullcontext()

GL_TIMESTAMP = 0x8E28
GL_QUERY_RESULT = 0x8866
_GEN = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.POINTER(ctypes.c_uint))
_COUNTER = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint)
_RESULT = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_uint64))


class _FrameClock:
    """RING pairs of GL_TIMESTAMP queries: the frame's first and last GPU timestamps (moderngl has
    no timestamp query; the context's own loader gives glQueryCounter). Pooled per context."""

    def __init__(self, ctx):
        gen, self._counter, self._result = (gl_function(ctx, name, proto, "the frame's GPU time (ARB_timer_query)")
                                            for name, proto in (("glGenQueries", _GEN), ("glQueryCounter", _COUNTER),
                                                                ("glGetQueryObjectui64v", _RESULT)))
        ids = (ctypes.c_uint * (2 * RING))()
        gen(2 * RING, ids)
        self.begin_ids, self.end_ids = list(ids[:RING]), list(ids[RING:])
        self.pending = [None] * RING
        self._value = ctypes.c_uint64(0)

    def stamp(self, query_id: int) -> None:
        self._counter(query_id, GL_TIMESTAMP)

    def elapsed_ms(self, slot: int) -> float:
        """The slot's frame in ms (waits for the GPU if it has not reached the frame's end)."""
        self._result(self.begin_ids[slot], GL_QUERY_RESULT, ctypes.byref(self._value))
        t0 = self._value.value
        self._result(self.end_ids[slot], GL_QUERY_RESULT, ctypes.byref(self._value))
        return (self._value.value - t0) / 1e6


_CLOCKS: "weakref.WeakKeyDictionary[moderngl.Context, list[_FrameClock]]" = weakref.WeakKeyDictionary()


# per context: (timer rings, timer + samples-passed rings)
_POOLS: "weakref.WeakKeyDictionary[moderngl.Context, tuple[list[_Ring], list[_Ring]]]" = weakref.WeakKeyDictionary()


def _context_pool(ctx, samples: bool = False) -> list:
    pools = _POOLS.get(ctx)
    if pools is None:
        pools = _POOLS[ctx] = ([], [])
        # llvmpipe's first query of a context reads 2^32-1 ns; warm that up here, ignored.
        q = ctx.query(time=True)
        with q:
            pass
        _ = q.elapsed
    return pools[samples]


class GpuTimers:
    def __init__(self, ctx: moderngl.Context, enabled: bool = True, count_samples: bool = False):
        self.ctx = ctx
        self.enabled = enabled
        self.count_samples = count_samples  # also GL_SAMPLES_PASSED per scope (ScopeStats.counts)
        self.serialize = False  # finish() before each scope: its own commands alone (see above)
        self.frame = 0
        self._rings: dict[str, _Ring] = {}
        self.stats: dict[str, ScopeStats] = {}
        self.order: list[str] = []  # first-seen order, for stable tables
        self._open: str | None = None
        self.cpu_ms: deque = deque(maxlen=HISTORY)
        self._cpu_t0 = 0.0
        self._pool: list[_Ring] = _context_pool(ctx, count_samples) if enabled else []
        self.frame_stats = ScopeStats("frame")  # the frame's own GPU time (GL_TIMESTAMP pair)
        self._clock: _FrameClock | None = None
        if enabled:
            clocks = _CLOCKS.setdefault(ctx, [])
            self._clock = clocks.pop() if clocks else _FrameClock(ctx)
            self._clock.pending = [None] * RING

    def begin_frame(self):
        self._cpu_t0 = time.perf_counter()
        clock = self._clock
        if clock is not None:
            slot = self.frame % RING
            self._collect_frame(slot)
            clock.stamp(clock.begin_ids[slot])

    def end_frame(self):
        clock = self._clock
        if clock is not None:
            slot = self.frame % RING
            clock.stamp(clock.end_ids[slot])
            clock.pending[slot] = self.frame
        self.cpu_ms.append((time.perf_counter() - self._cpu_t0) * 1e3)
        self.frame += 1

    def _collect_frame(self, slot: int) -> None:
        f = self._clock.pending[slot]
        if f is not None:
            self._clock.pending[slot] = None
            ms = self._clock.elapsed_ms(slot)
            if 0 <= ms < 4294.967295:  # llvmpipe's invalid reads, as the scopes'
                self.frame_stats.add(ms, f)

    def frame_summary(self, window: int = 60) -> dict:
        """The frame's own GPU time (first to last command), as a scope's summary."""
        return self.frame_stats.summary(window)

    def untimed_ms(self, window: int = 60) -> float | None:
        """The frame's mean GPU time less the sum of the means of the scopes timed in the same
        ``window`` frames: what no scope holds (a scope that ran in only some of them counts its
        own mean, so this is an estimate there). None before both are measured."""
        frame = self.frame_stats.summary(window)
        scopes = [st.summary(window)["mean"] for st in self.stats.values()
                  if st.samples and st.last_frame >= self.frame - window]
        if not frame["n"] or not scopes:
            return None
        return frame["mean"] - fsum(scopes)

    def scope(self, name: str):
        """Context manager timing its block as scope ``name`` (nothing when disabled)."""
        return _Scope(self, name) if self.enabled else _NO_SCOPE

    def _open_scope(self, name: str):
        if self._open is not None:
            raise RuntimeError(f"GPU timer scope '{name}' opened inside '{self._open}': GL timer queries cannot nest")
        ring = self._rings.get(name)
        if ring is None:
            ring = self._rings[name] = self._pool.pop() if self._pool else _Ring(self.ctx, self.count_samples)
            ring.pending = [None] * RING
            self.stats[name] = ScopeStats(name)
            self.order.append(name)
        slot = self.frame % RING
        self._collect(name, ring, slot)
        q = ring.queries[slot]
        if self.serialize:
            self.ctx.finish()
        self._open = name
        try:
            q.__enter__()
        except BaseException:
            self._open = None
            raise
        return ring, slot, q

    def _collect(self, name, ring, slot):
        f = ring.pending[slot]
        if f is not None:
            q = ring.queries[slot]
            ns = q.elapsed
            ring.pending[slot] = None
            stats = self.stats[name]
            stats.results_read += 1
            if 0 <= ns < 4294967295:
                stats.add(ns / 1e6, f)
            if self.count_samples:  # a count stands even where llvmpipe's time does not
                stats.counts.append(q.samples)

    def drain(self):
        """Read every pending query (call after ctx.finish(); this may wait for the GPU)."""
        if self._clock is not None:
            for slot in sorted(range(RING), key=lambda s: self._clock.pending[s] if self._clock.pending[s] is not None else -1):
                self._collect_frame(slot)
        for name, ring in self._rings.items():
            for slot in sorted(range(RING), key=lambda s: ring.pending[s] if ring.pending[s] is not None else -1):
                self._collect(name, ring, slot)

    def latest_counts(self) -> dict[str, int]:
        """{scope: samples passed} of the newest frame each scope counted (count_samples)."""
        return {n: self.stats[n].counts[-1] for n in self.order if self.stats[n].counts}

    def table(self, window: int = 60, since: int | None = None) -> list[tuple[str, dict]]:
        """(scope, summary) in first-seen order; with ``since``, only the scopes timed in frame
        ``since`` or later (the others' summaries are not computed)."""
        live = lambda s: since is None or (s.samples and s.last_frame >= since)
        return [(n, self.stats[n].summary(window)) for n in self.order if live(self.stats[n])]

    def forget(self, prefix: str = ""):
        """Drop scopes (e.g. after a pass is reconfigured) so stale numbers are not shown; with no
        prefix, the frame's own times too."""
        if not prefix:
            self.frame_stats = ScopeStats("frame")
        for n in [n for n in self.order if n.startswith(prefix)]:
            self._pool.append(self._rings.pop(n))
            self.stats.pop(n)
            self.order.remove(n)

    def release(self):
        self._pool.extend(self._rings.values())
        self._rings.clear()
        if self._clock is not None:
            _CLOCKS.setdefault(self.ctx, []).append(self._clock)
            self._clock = None
