"""Declared pipeline state and Drawables (app/gpu/state.py)."""
import moderngl
import numpy as np

from app.gpu.programs import ShaderLibrary
from app.gpu.state import ADDITIVE_BLEND, NEUTRAL, Drawables, PipelineState


def _draw_two_triangles(ctx, state, zs=(0.5, -0.5)):
    """Two full-screen triangles of value 0.25 at NDC depths ``zs``, in that order, over 0.5
    under ``state``; returns the R channel of the result, float."""
    tex = ctx.texture((4, 4), 4, dtype="f4")
    depth = ctx.depth_texture((4, 4))
    fbo = ctx.framebuffer([tex], depth)
    prog = ctx.program(vertex_shader="""#version 450 core
        uniform float u_z;
        void main() { vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2); gl_Position = vec4(p * 2.0 - 1.0, u_z, 1.0); }""",
                       fragment_shader="""#version 450 core
        out vec4 c; void main() { c = vec4(0.25); }""")
    vao = ctx.vertex_array(prog, [])
    try:
        fbo.use()
        fbo.clear(0.5, 0.5, 0.5, 0.5, depth=1.0)
        state.apply(ctx)
        state.target(fbo)
        for z in zs:
            prog["u_z"].value = z
            vao.render(vertices=3)
        return np.frombuffer(tex.read(), np.float32).reshape(4, 4, 4)[..., 0]
    finally:
        NEUTRAL.apply(ctx)
        ctx.detect_framebuffer(0).use()  # never release a bound framebuffer (moderngl rebinds it)
        for o in (vao, prog, fbo, depth, tex):
            o.release()


def test_each_declared_state_draws_as_gl_says(ctx):
    # Neutral: the last triangle replaces the clear; additive blending: 0.5 + 0.25 + 0.25.
    np.testing.assert_allclose(_draw_two_triangles(ctx, NEUTRAL), 0.25)
    np.testing.assert_allclose(_draw_two_triangles(ctx, PipelineState(blend=ADDITIVE_BLEND)), 1.0)
    near_then_far = (-0.5, 0.5)
    # Depth test with writes: the far triangle, drawn second, fails against the near one's depth.
    tested = PipelineState(depth_test=True, blend=ADDITIVE_BLEND)
    np.testing.assert_allclose(_draw_two_triangles(ctx, tested, near_then_far), 0.75)
    # Without depth writes both pass against the cleared depth (what the particles pass relies on).
    unwritten = PipelineState(depth_test=True, depth_write=False, blend=ADDITIVE_BLEND)
    np.testing.assert_allclose(_draw_two_triangles(ctx, unwritten, near_then_far), 1.0)
    assert PipelineState(depth_test=True).flags == moderngl.DEPTH_TEST
    assert PipelineState(cull=True, blend=ADDITIVE_BLEND).flags == moderngl.CULL_FACE | moderngl.BLEND


def test_neutral_state_turns_off_what_a_pass_turned_on(ctx):
    PipelineState(depth_test=True, depth_write=False, cull=True, blend=ADDITIVE_BLEND).apply(ctx)
    NEUTRAL.apply(ctx)
    np.testing.assert_allclose(_draw_two_triangles(ctx, NEUTRAL), 0.25)


def test_drawables_rebuild_on_reload_and_on_a_new_buffer_only(ctx, tmp_path):
    (tmp_path / "t").mkdir()
    (tmp_path / "t/p.vert").write_text("layout(location = 0) in vec2 in_p;\nvoid main() { gl_Position = vec4(in_p, 0.0, 1.0); }\n")
    (tmp_path / "t/p.frag").write_text("out vec4 c;\nvoid main() { c = vec4(1.0); }\n")
    lib = ShaderLibrary(ctx, tmp_path)
    handle = lib.program("t/p.vert", "t/p.frag")
    drawables = Drawables(ctx)
    a = ctx.buffer(np.zeros(6, np.float32).tobytes())
    b = ctx.buffer(np.zeros(6, np.float32).tobytes())
    try:
        first = drawables.vao(handle, [(a, "2f", "in_p")])
        assert drawables.vao(handle, [(a, "2f", "in_p")]) is first
        other = drawables.vao(handle, [(b, "2f", "in_p")])
        assert other is not first
        assert handle.try_rebuild()  # what hot reload does
        rebuilt = drawables.vao(handle, [(b, "2f", "in_p")])
        assert rebuilt is not other and rebuilt.program is handle.program
        assert len(drawables._vaos) == 1  # one VAO per handle, the old ones released
    finally:
        drawables.release()
        a.release()
        b.release()
        lib.release()
