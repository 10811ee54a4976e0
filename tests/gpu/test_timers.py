"""GPU timer rings: results arrive a few frames late without stalling, scopes never nest."""
import pytest

from app.gpu.timers import RING, GpuTimers


def test_ring_reports_after_reuse_and_on_drain(ctx):
    t = GpuTimers(ctx)
    fbo = ctx.simple_framebuffer((8, 8))
    fbo.use()
    for _ in range(RING + 2):
        t.begin_frame()
        with t.scope("a"):
            fbo.clear(0.0, 0.0, 0.0)
        t.end_frame()
    # Slots are read when reused: RING + 2 frames leave 2 results read, RING pending.
    assert t.stats["a"].results_read == 2
    ctx.finish()
    t.drain()
    assert t.stats["a"].results_read == RING + 2
    assert len(t.cpu_ms) == RING + 2
    assert t.table()[0][0] == "a"
    fbo.release()


def test_scopes_cannot_nest(ctx):
    t = GpuTimers(ctx)
    with pytest.raises(RuntimeError, match="cannot nest"):
        with t.scope("outer"):
            with t.scope("inner"):
                pass


class _CountingCtx:
    """The context with its finish() calls counted (moderngl's Context takes no new attributes
    on its methods, so the timers get this wrapper)."""

    def __init__(self, ctx):
        self._ctx, self.finishes = ctx, 0

    def finish(self):
        self.finishes += 1
        self._ctx.finish()

    def __getattr__(self, name):
        return getattr(self._ctx, name)


def test_serialized_scopes_start_on_an_idle_gpu(ctx):
    """serialize: the GPU is drained (finish) before each scope begins, and only then."""
    counting = _CountingCtx(ctx)
    t = GpuTimers(counting)
    fbo = ctx.simple_framebuffer((8, 8))
    fbo.use()
    try:
        for serialize, want in ((False, 0), (True, 3)):
            counting.finishes = 0
            t.serialize = serialize
            for name in ("a", "b", "c"):
                with t.scope(name):
                    fbo.clear(0.0, 0.0, 0.0)
            assert counting.finishes == want
        assert ctx.error == "GL_NO_ERROR"
    finally:
        fbo.release()
