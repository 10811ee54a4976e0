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
