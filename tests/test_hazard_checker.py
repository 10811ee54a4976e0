"""The hazard checker (tests/gl_hazards.py) on tiny program pairs: each pair with its barrier
missing is reported with the right bit and writer, with the right barrier it is not, and with a
barrier of another bit it still is. What each pair needs is the GL 4.5 spec's table of barrier
bits (7.13.2), not anything the checker computes."""
import inspect

import moderngl
import numpy as np
import pytest

from app.gpu import glext
from gl_hazard_glsl import READ, WRITE, declared_access, declared_image_formats
from gl_hazards import HazardRecorder

HEAD = "#version 450 core\nlayout(local_size_x = 4) in;\n"
WRITE_SSBO = HEAD + "layout(std430, binding = 0) writeonly buffer Out { uint v[]; };\n" \
                    "void main() { v[gl_GlobalInvocationID.x] = gl_GlobalInvocationID.x + 1u; }"
READ_SSBO = HEAD + "layout(std430, binding = 0) readonly buffer In { uint a[]; };\n" \
                   "layout(std430, binding = 1) writeonly buffer Out { uint b[]; };\n" \
                   "void main() { b[gl_GlobalInvocationID.x] = a[gl_GlobalInvocationID.x] * 2u; }"
READ_UBO = HEAD + "layout(std140, binding = 2) uniform Params { uvec4 p; };\n" \
                  "layout(std430, binding = 1) writeonly buffer Out { uint b[]; };\n" \
                  "void main() { b[gl_GlobalInvocationID.x] = p.x; }"
STORE_IMAGE = "#version 450 core\nlayout(local_size_x = 4, local_size_y = 4) in;\n" \
              "layout(r32f, binding = 0) writeonly uniform image2D u_img;\n" \
              "void main() { imageStore(u_img, ivec2(gl_GlobalInvocationID.xy), vec4(1.0)); }"
FETCH_TEXTURE = HEAD + "uniform sampler2D u_tex;\n" \
                       "layout(std430, binding = 1) writeonly buffer Out { float b[]; };\n" \
                       "void main() { b[gl_GlobalInvocationID.x] = texelFetch(u_tex, ivec2(gl_GlobalInvocationID.x, 0), 0).r; }"
STORE_LAYER = "#version 450 core\nlayout(local_size_x = 4, local_size_y = 4) in;\n" \
              "layout(rgba8, binding = 0) writeonly uniform image2DArray u_layers;\n" \
              "void main() { imageStore(u_layers, ivec3(gl_GlobalInvocationID.xy, 1), vec4(1.0)); }"
VERT = "#version 450 core\nin float in_x;\nvoid main() { gl_Position = vec4(in_x, 0.0, 0.0, 1.0); gl_PointSize = 1.0; }"
FRAG = "#version 450 core\nout vec4 color;\nvoid main() { color = vec4(1.0); }"


@pytest.fixture
def objects(ctx):
    made = []

    def keep(obj):
        made.append(obj)
        return obj

    yield keep
    ctx.detect_framebuffer(0).use()
    for obj in reversed(made):
        obj.release()


def _missing(rec) -> list[str]:
    return sorted({h.missing for h in rec.hazards})


def _ssbo_writer(ctx, keep, size=64):
    buf = keep(ctx.buffer(reserve=size))
    writer = keep(ctx.compute_shader(WRITE_SSBO))
    return buf, writer


def _writer_and_reader(ctx, keep, source=READ_SSBO):
    """(buffer, its writer, an output buffer, a reader program of ``source``)."""
    buf, writer = _ssbo_writer(ctx, keep)
    return buf, writer, keep(ctx.buffer(reserve=64)), keep(ctx.compute_shader(source))


# reader -> (its source, how the written buffer is bound for it, the bit it needs, another bit)
SSBO_READERS = {
    "storage block": (READ_SSBO, lambda buf: buf.bind_to_storage_buffer(0), "SHADER_STORAGE_BARRIER_BIT",
                      moderngl.UNIFORM_BARRIER_BIT),
    "uniform block": (READ_UBO, lambda buf: buf.bind_to_uniform_block(2), "UNIFORM_BARRIER_BIT",
                      moderngl.SHADER_STORAGE_BARRIER_BIT),
}


@pytest.mark.parametrize("reader", list(SSBO_READERS))
@pytest.mark.parametrize("barrier", [None, "right", "other"])
def test_ssbo_write_then_storage_or_uniform_block_read(ctx, objects, reader, barrier):
    source, bind, needed, other = SSBO_READERS[reader]
    with HazardRecorder(ctx) as rec:
        buf, writer, out, program = _writer_and_reader(ctx, objects, source)
        buf.bind_to_storage_buffer(0)
        writer.run(4)
        if barrier is not None:
            ctx.memory_barrier(getattr(moderngl, needed) if barrier == "right" else other)
        bind(buf)
        out.bind_to_storage_buffer(1)
        program.run(4)
    assert _missing(rec) == ([] if barrier == "right" else [needed])
    if barrier != "right":
        h = rec.hazards[0]
        assert h.key == ("buffer", buf.glo) and h.writer.program == f"program {writer.glo}"
        assert ("storage block In (binding 0)" if reader == "storage block" else "uniform block Params (binding 2)") \
            in rec.report()


@pytest.mark.parametrize("barrier, expected", [
    (None, ["TEXTURE_FETCH_BARRIER_BIT"]),
    (moderngl.TEXTURE_FETCH_BARRIER_BIT, []),
    (moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT, ["TEXTURE_FETCH_BARRIER_BIT"]),
])
def test_image_store_then_texel_fetch(ctx, objects, barrier, expected):
    with HazardRecorder(ctx) as rec:
        tex = objects(ctx.texture((4, 4), 1, dtype="f4"))
        out = objects(ctx.buffer(reserve=64))
        store = objects(ctx.compute_shader(STORE_IMAGE))
        fetch = objects(ctx.compute_shader(FETCH_TEXTURE))
        tex.bind_to_image(0, read=False, write=True)
        store.run(1, 1)
        if barrier is not None:
            ctx.memory_barrier(barrier)
        tex.use(3)
        fetch["u_tex"] = 3
        out.bind_to_storage_buffer(1)
        fetch.run(1)
    assert _missing(rec) == expected
    if expected:
        assert rec.hazards[0].key == ("texture", tex.glo)


@pytest.mark.parametrize("indexed", [False, True])
@pytest.mark.parametrize("barrier", [None, "right"])
def test_ssbo_write_then_vertex_attribute_or_element_buffer(ctx, objects, indexed, barrier):
    bit = moderngl.ELEMENT_ARRAY_BARRIER_BIT if indexed else moderngl.VERTEX_ATTRIB_ARRAY_BARRIER_BIT
    with HazardRecorder(ctx) as rec:
        written, writer = _ssbo_writer(ctx, objects)
        coherent = objects(ctx.buffer(np.zeros(16, np.float32).tobytes()))  # written by the CPU only
        prog = objects(ctx.program(vertex_shader=VERT, fragment_shader=FRAG))
        if indexed:
            vao = objects(ctx.vertex_array(prog, [(coherent, "f", "in_x")], index_buffer=written))
        else:
            vao = objects(ctx.vertex_array(prog, [(written, "f", "in_x")]))
        fbo = objects(ctx.framebuffer([objects(ctx.texture((4, 4), 4))]))
        written.bind_to_storage_buffer(0)
        writer.run(4)
        if barrier:
            ctx.memory_barrier(bit)
        fbo.use()
        vao.render(moderngl.POINTS, vertices=4)
    expected = [] if barrier else ["ELEMENT_ARRAY_BARRIER_BIT" if indexed else "VERTEX_ATTRIB_ARRAY_BARRIER_BIT"]
    assert _missing(rec) == expected
    assert all(h.key == ("buffer", written.glo) for h in rec.hazards)


@pytest.mark.parametrize("barrier", [None, "right"])
def test_shader_writes_then_cpu_readbacks(ctx, objects, barrier):
    with HazardRecorder(ctx) as rec:
        tex = objects(ctx.texture((4, 4), 1, dtype="f4"))
        store = objects(ctx.compute_shader(STORE_IMAGE))
        buf, writer = _ssbo_writer(ctx, objects)
        tex.bind_to_image(0, read=False, write=True)
        store.run(1, 1)
        buf.bind_to_storage_buffer(0)
        writer.run(4)
        if barrier:
            ctx.memory_barrier(moderngl.TEXTURE_UPDATE_BARRIER_BIT | moderngl.BUFFER_UPDATE_BARRIER_BIT)
        texels = np.frombuffer(tex.read(), np.float32)
        words = np.frombuffer(buf.read(), np.uint32)
    assert _missing(rec) == ([] if barrier else ["BUFFER_UPDATE_BARRIER_BIT", "TEXTURE_UPDATE_BARRIER_BIT"])
    assert {h.key for h in rec.hazards} == (set() if barrier else {("texture", tex.glo), ("buffer", buf.glo)})
    assert (texels == 1.0).all() and (words == np.arange(1, 17)).all()  # the commands still ran


@pytest.mark.parametrize("barrier", [None, "right"])
def test_image_store_then_render_into_a_layer_attached_by_glext(ctx, objects, barrier):
    """glext.attach_layers re-points attachments with raw GL: the checker asks the driver."""
    with HazardRecorder(ctx) as rec:
        layers = objects(ctx.texture_array((4, 4, 2), 4))
        fbo = objects(ctx.framebuffer([layers]))
        store = objects(ctx.compute_shader(STORE_LAYER))
        prog = objects(ctx.program(vertex_shader=VERT, fragment_shader=FRAG))
        vao = objects(ctx.vertex_array(prog, [(objects(ctx.buffer(np.zeros(4, np.float32).tobytes())), "f", "in_x")]))
        layers.bind_to_image(0, read=False, write=True)
        store.run(1, 1)
        if barrier:
            ctx.memory_barrier(moderngl.FRAMEBUFFER_BARRIER_BIT)
        glext.attach_layers(ctx, fbo, layers, 1)
        vao.render(moderngl.POINTS, vertices=4)
    assert _missing(rec) == ([] if barrier else ["FRAMEBUFFER_BARRIER_BIT"])


def test_a_hazard_across_frames_names_the_earlier_frame(ctx, objects):
    with HazardRecorder(ctx) as rec:
        buf, writer = _ssbo_writer(ctx, objects)
        with rec.label("end of frame"):
            buf.bind_to_storage_buffer(0)
            writer.run(4)
        rec.next_frame()
        with rec.label("start of frame"):
            buf.write(bytes(64))
    assert _missing(rec) == ["BUFFER_UPDATE_BARRIER_BIT"]
    assert "start of frame" in rec.report() and "end of frame" in rec.report() and "previous frame" in rec.report()


def test_the_moderngl_classes_are_restored(ctx):
    before = (moderngl.ComputeShader.run, moderngl.Buffer.read, moderngl.Context.memory_barrier)
    with HazardRecorder(ctx):
        assert moderngl.ComputeShader.run is not before[0]
    assert (moderngl.ComputeShader.run, moderngl.Buffer.read, moderngl.Context.memory_barrier) == before


def test_declared_access_reads_qualifiers_defines_and_the_arm_of_an_if_the_variant_compiles():
    src = """#version 450 core
#define ACCESS writeonly
layout(std430, binding = 0) readonly buffer A { uint a[]; };
layout(std430, binding = 1) ACCESS restrict buffer B { uint b[]; };
layout(std430, binding = 2) buffer C { uint c[]; };  // readonly in a comment does not count
#if X
layout(r32f, binding = 0) writeonly uniform image2D u_img;
#else
layout(r32f, binding = 0) uniform readonly image2D u_img;
#endif
layout(r32ui, binding = 1) uniform coherent uimage2DArray u_acc;
"""
    blocks, images = declared_access(src)
    assert blocks == {"A": {READ}, "B": {WRITE}, "C": {READ, WRITE}}
    assert images == {"u_img": {READ}, "u_acc": {READ, WRITE}}  # X is undefined: the #else arm
    blocks, images = declared_access(src.replace("#if X", "#if !X"))
    assert images == {"u_img": {WRITE}, "u_acc": {READ, WRITE}}


def test_declared_image_formats_follow_the_variant_defines():
    src = """#version 450 core
#define FMT_A 1
#if FMT_A
#define FORMAT rgba16f
#else
#define FORMAT rgba8
#endif
layout(FORMAT, binding = 0) uniform restrict image2DArray u_psm;
layout(binding = 1) writeonly uniform image2D u_out;  // a writeonly image may leave the format out
"""
    assert declared_image_formats(src) == {"u_psm": {"rgba16f"}, "u_out": {None}}
    assert declared_image_formats(src.replace("FMT_A 1", "FMT_A 0")) == {"u_psm": {"rgba8"}, "u_out": {None}}


@pytest.mark.parametrize("dtype, components, reported", [("f4", 1, False), ("f1", 4, True), ("u4", 1, True)])
def test_an_image_unit_bound_in_another_format_than_declared_is_reported(ctx, objects, dtype, components, reported):
    """STORE_IMAGE declares r32f; GL leaves the store undefined into a unit of another format."""
    tex = objects(ctx.texture((4, 4), components, dtype=dtype))
    with HazardRecorder(ctx) as rec:
        program = objects(ctx.compute_shader(STORE_IMAGE))
        tex.bind_to_image(0, read=False, write=True)
        program.run(1, 1)
        ctx.memory_barrier()
    assert bool(rec.mismatches) == reported, rec.report()
    if reported:
        assert "image u_img is declared r32f" in rec.mismatches[0]


FETCH_UINT = FETCH_TEXTURE.replace("uniform sampler2D u_tex", "uniform usampler2D u_tex").replace(
    "texelFetch(u_tex, ivec2(gl_GlobalInvocationID.x, 0), 0).r", "float(texelFetch(u_tex, ivec2(gl_GlobalInvocationID.x, 0), 0).r)")


def _sample(ctx, objects, source, tex, sampler=None):
    out = objects(ctx.buffer(reserve=16))
    with HazardRecorder(ctx) as rec:
        program = objects(ctx.compute_shader(source))
        tex.use(0)
        if sampler is not None:
            sampler.use(0)
        program["u_tex"] = 0
        out.bind_to_storage_buffer(1)
        program.run(1)
        ctx.memory_barrier()
        if sampler is not None:
            sampler.clear(0)
    return rec.mismatches


def test_a_sampler_of_another_kind_than_its_texture_is_reported(ctx, objects):
    """GL 4.5 11.1.3.5: float, int and uint samplers read float, int and uint formats only."""
    floats = objects(ctx.texture((4, 1), 1, dtype="f4"))
    uints = objects(ctx.texture((4, 1), 1, dtype="u4"))
    uints.filter = (moderngl.NEAREST, moderngl.NEAREST)
    assert _sample(ctx, objects, FETCH_TEXTURE, floats) == []
    assert _sample(ctx, objects, FETCH_UINT, uints) == []
    assert "a uint sampler reads a texture of float" in _sample(ctx, objects, FETCH_UINT, floats)[0]
    assert "a float sampler reads a texture of uint" in _sample(ctx, objects, FETCH_TEXTURE, uints)[0]


def test_an_integer_texture_with_linear_filtering_is_reported_incomplete(ctx, objects):
    uints = objects(ctx.texture((4, 1), 1, dtype="u4"))
    uints.filter = (moderngl.LINEAR, moderngl.LINEAR)
    assert "is incomplete" in _sample(ctx, objects, FETCH_UINT, uints)[0]
    nearest = objects(ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST)))
    assert _sample(ctx, objects, FETCH_UINT, uints, sampler=nearest) == []  # the sampler object's filter counts


def test_a_depth_texture_with_its_compare_mode_on_read_by_a_plain_sampler_is_reported(ctx, objects):
    depth = objects(ctx.depth_texture((4, 1)))
    depth.compare_func = "<="
    assert "COMPARE_REF_TO_TEXTURE" in _sample(ctx, objects, FETCH_TEXTURE, depth)[0]
    values = objects(ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST), compare_func=""))
    assert _sample(ctx, objects, FETCH_TEXTURE, depth, sampler=values) == []


def _site_of_next_line() -> str:
    """The caller's next line: where the barrier under test is called."""
    frame = inspect.currentframe().f_back
    return f"tests/test_hazard_checker.py:{frame.f_lineno + 1}"


def test_a_barrier_that_orders_nothing_is_told_apart_from_one_that_orders_a_read(ctx, objects):
    with HazardRecorder(ctx) as rec:
        buf, writer, out, reader = _writer_and_reader(ctx, objects)
        buf.bind_to_storage_buffer(0)
        idle = _site_of_next_line()
        ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT)  # nothing written yet: orders nothing
        writer.run(4)
        wrong = _site_of_next_line()
        ctx.memory_barrier(moderngl.UNIFORM_BARRIER_BIT)  # a bit no later access goes through
        needed = _site_of_next_line()
        ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT)
        out.bind_to_storage_buffer(1)
        reader.run(4)
    assert {idle, wrong, needed} <= set(rec.barrier_sites)
    assert needed in rec.used_sites and idle not in rec.used_sites and wrong not in rec.used_sites


def test_a_barrier_between_a_read_and_a_later_store_is_used(ctx, objects):
    """Write after read: the store must not overtake the earlier dispatch's loads, which only a
    barrier between the two dispatches orders."""
    with HazardRecorder(ctx) as rec:
        buf, writer, out, reader = _writer_and_reader(ctx, objects)
        buf.bind_to_storage_buffer(0)
        out.bind_to_storage_buffer(1)
        reader.run(4)  # reads buf (never written: no pending bit)
        between = _site_of_next_line()
        ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT)
        writer.run(4)  # stores into buf
    assert between in rec.used_sites and not rec.hazards
