"""GPU timer rings: results arrive a few frames late without stalling, scopes never nest."""
import numpy as np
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


def _triangles(ctx, corners):
    prog = ctx.program(vertex_shader="#version 430\nin vec2 p; void main() { gl_Position = vec4(p, 0.0, 1.0); }",
                       fragment_shader="#version 430\nout vec4 c; void main() { c = vec4(1.0); }")
    vbo = ctx.buffer(np.asarray(corners, np.float32).tobytes())
    return prog, vbo, ctx.vertex_array(prog, [(vbo, "2f", "p")])


def test_counted_scopes_give_the_samples_each_draw_wrote(ctx):
    """count_samples: per scope, the samples that passed (GL_SAMPLES_PASSED), in closed form:
    a full-screen pair of triangles writes every pixel once, the left half of the screen half
    of them, a clear or a compute dispatch none; the plain timers count nothing."""
    w, h = 40, 24
    fbo = ctx.simple_framebuffer((w, h))
    full = [-1, -1, 1, -1, 1, 1, -1, -1, 1, 1, -1, 1]
    left = [-1, -1, 0, -1, 0, 1, -1, -1, 0, 1, -1, 1]
    made = [_triangles(ctx, full), _triangles(ctx, left)]
    compute = ctx.compute_shader("#version 430\nlayout(local_size_x = 1) in; void main() {}")
    counted, plain = GpuTimers(ctx, count_samples=True), GpuTimers(ctx)
    try:
        fbo.use()
        for t in (counted, plain):
            for frame in range(3):
                t.begin_frame()
                with t.scope("clear"):
                    fbo.clear(0.0, 0.0, 0.0)
                with t.scope("full"):
                    for _ in range(frame + 1):  # overdraw counts: frame + 1 layers
                        made[0][2].render()
                with t.scope("left"):
                    made[1][2].render()
                with t.scope("compute"):
                    compute.run(1)
                t.end_frame()
            ctx.finish()
            t.drain()
        assert ctx.error == "GL_NO_ERROR"
        assert list(counted.stats["full"].counts) == [w * h, 2 * w * h, 3 * w * h]
        assert counted.latest_counts() == {"clear": 0, "full": 3 * w * h, "left": w * h // 2, "compute": 0}
        assert plain.latest_counts() == {} and len(plain.stats["full"].samples) == 3
    finally:
        for prog, vbo, vao in made:
            vao.release(), vbo.release(), prog.release()
        compute.release()
        fbo.release()
        counted.release(), plain.release()
