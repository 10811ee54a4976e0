"""particles.expand = vertex (vertex pulling, app/passes/particles.py) against the reference
geometry-shader draw: the same vertices, the same image, on every caller of the raster draw, and
no per-frame uniform writes or buffer uploads of its own.

Measured on llvmpipe (Mesa, 192x108, 2048 particles of the default test scene): the vertices both
paths hand the rasterizer, captured by transform feedback, are bit-identical; the HDR images
differ by at most 1 float16 ulp at a handful of pixels (5 full-res, 11 half-res with edge refine,
6 with psm.fetch=particle, 0 with one particle), which llvmpipe's rasterization of the two
pipelines makes from the same vertices; on the final 8-bit image that is 0 pixels off except 1
pixel off by 1/255 at half-res with edge refine. The bounds below sit just above that. With
psm.fetch=vertex the same holds of the tessellated quads (their vertices bit-identical, the
shadow fetched at each included), up to 2 ulps at 4 pixels at 4x4 cells.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from app import ROOT
from app.bench.cpu_profile import frame_profile
from app.capture import render_headless
from app.errors import GpuError
from app.gpu.interface import BlockBuffer
from app.particles.bindings import CONSTANTS as BINDINGS
from app.passes import particles as particles_pass
from app.renderer import Renderer
from app.settings import SCHEMA_BY_KEY
from app.ssao.reference import texture_to_array
from conftest import small_settings

FINAL_MAX_255 = 1      # the final image: at most 1/255 a channel ...
FINAL_MAX_PIXELS = 3   # ... at no more than this many pixels (measured: 0, or at half + edge refine 1 with the
                       # SSAO defaults before issue 35, 3 with its stronger AO under the same HDR ulps)
HDR_MAX_ULPS = 1       # the HDR image: float16 values at most 1 ulp apart ...
HDR_MAX_PIXELS = 16    # ... at no more than this many pixels (measured: at most 11)
# psm.fetch=vertex, 4x4 cells: 16 times the triangles, each vertex interpolating a shadow of its
# own, measured 2 ulps at 4 pixels (the final image within the bounds above)
HDR_ULPS_OF = {"fetch_vertex_4": 2}

CASES = {
    "full": {},
    "half+edge_refine": {"particles.resolution": "half", "particles.edge_refine": True},
    "fetch_particle": {"psm.fetch": "particle"},
    "fetch_vertex_2": {"psm.fetch": "vertex", "psm.fetch_grid": 2},
    "fetch_vertex_4": {"psm.fetch": "vertex", "psm.fetch_grid": 4},  # HDR: 2 ulps at 4 pixels (HDR_ULPS_OF)
    "one_particle": {"particles.count": 1},
}


def _render(ctx, scene, expand, **overrides):
    """(final RGBA uint8, HDR float16, the particle count) of one headless frame."""
    renderer, frame = render_headless(ctx, scene, small_settings(scene, **{**overrides, "particles.expand": expand}))
    try:
        assert ctx.error == "GL_NO_ERROR"
        hdr = texture_to_array(frame["hdr"]).astype(np.float16)
        return renderer.read_color(), hdr, frame.particles.count
    finally:
        renderer.release()


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| in float16 ulps (sign-magnitude bits made monotonic), per element."""
    def ordered(x):
        bits = np.ascontiguousarray(x).view(np.uint16).astype(np.int32)
        return np.where(bits & 0x8000, 0x8000 - bits, bits)
    return np.abs(ordered(a) - ordered(b))


@pytest.mark.parametrize("case", sorted(CASES))
def test_vertex_pulling_gives_the_geometry_shaders_image(ctx, default_scene, case):
    color_ref, hdr_ref, n = _render(ctx, default_scene, "geometry", **CASES[case])
    color, hdr, _ = _render(ctx, default_scene, "vertex", **CASES[case])
    bare, _, _ = _render(ctx, default_scene, "geometry", **{**CASES[case], "particles.count": 0})
    assert n == CASES[case].get("particles.count", 2048)
    covered = np.abs(color_ref[..., :3].astype(np.int16) - bare[..., :3]).max(axis=2) > 0
    assert covered.sum() > (0 if n == 1 else 500), "the particles must show for the comparison to mean anything"
    off = np.abs(color[..., :3].astype(np.int16) - color_ref[..., :3]).max(axis=2)
    assert off.max() <= FINAL_MAX_255 and (off > 0).sum() <= FINAL_MAX_PIXELS, (case, off.max(), (off > 0).sum())
    ulps = _ulps(hdr, hdr_ref).max(axis=2)
    most = HDR_ULPS_OF.get(case, HDR_MAX_ULPS)
    assert ulps.max() <= most and (ulps > 0).sum() <= HDR_MAX_PIXELS, (case, ulps.max(), (ulps > 0).sum())


def test_one_particle_is_drawn_by_both(ctx, default_scene):
    """A single particle shows (the pulled draw's 6 vertices are not lost) the same on both."""
    with_one, _, _ = _render(ctx, default_scene, "vertex", **{"particles.count": 1, "particles.radius": 0.5})
    reference, _, _ = _render(ctx, default_scene, "geometry", **{"particles.count": 1, "particles.radius": 0.5})
    bare, _, _ = _render(ctx, default_scene, "vertex", **{"particles.count": 0})
    covered = np.abs(reference[..., :3].astype(np.int16) - bare[..., :3]).max(axis=2) > 0
    assert covered.sum() > 50
    assert np.abs(with_one[..., :3].astype(np.int16) - reference[..., :3]).max() <= FINAL_MAX_255


def test_no_particles_no_draw_and_no_error(ctx, default_scene):
    color, hdr, n = _render(ctx, default_scene, "vertex", **{"particles.count": 0})
    color_ref, hdr_ref, _ = _render(ctx, default_scene, "geometry", **{"particles.count": 0})
    assert n == 0 and np.array_equal(color, color_ref) and np.array_equal(hdr.view(np.uint16), hdr_ref.view(np.uint16))


@pytest.mark.parametrize("resolution", ("full", "half"))
def test_the_tiled_blend_ignores_the_setting(ctx, default_scene, resolution):
    """particles.blend = tiled is compute: full-res, the same bits; half + edge refine, whose edge
    re-draw is a raster draw that follows the setting, within the raster draw's bounds."""
    over = {"particles.blend": "tiled", "particles.resolution": resolution, "particles.edge_refine": True}
    color_ref, hdr_ref, _ = _render(ctx, default_scene, "geometry", **over)
    color, hdr, _ = _render(ctx, default_scene, "vertex", **over)
    ulps = _ulps(hdr, hdr_ref).max(axis=2)
    if resolution == "full":
        assert ulps.max() == 0 and np.array_equal(color, color_ref)
    else:
        assert ulps.max() <= HDR_MAX_ULPS and (ulps > 0).sum() <= HDR_MAX_PIXELS


def _captured_vertices(ctx, renderer, frame, pull: bool, grid: int = 1) -> np.ndarray:
    """What the particle draw's vertex stages emit (one row per triangle vertex: clip position,
    offset, world point, colour and alpha, shadow), captured by transform feedback, triangle after
    triangle; ``grid`` > 1: psm.fetch=vertex's tessellated quads."""
    particles, n = renderer.pass_named("particles"), frame.particles.count
    varyings = ("gl_Position", "f_offset", "f_world", "f_color_alpha", "f_shadow")
    fetch = {"PSM_FETCH_PER_PARTICLE": 0, "PSM_FETCH_PER_VERTEX": int(grid > 1), "PARTICLE_FETCH_GRID": grid}
    handle = renderer.shaders.program("scene/particle.vert", None, None if pull else "scene/particle.geom",
                                      defines={**fetch, "PARTICLES_EDGE_ONLY": 0, "PARTICLES_VERTEX_PULL": int(pull)},
                                      varyings=varyings, includes=frame["particle_shadow"].includes)
    p, view = handle.program, frame.camera.view
    p["u_view_proj"].write(np.asarray(frame.camera.view_proj, np.float32).tobytes())
    p["u_cam_right"].value = tuple(float(x) for x in view[:3, 0])
    p["u_cam_up"].value = tuple(float(x) for x in view[:3, 1])
    shading = renderer.pass_named("particles")
    frame["shadow.depth"].use(0)
    p["u_shadow_map"].value = 0
    frame["particle_shadow"].bind(p, 1)
    frame["scene.light"].bind()
    vertices = 6 * grid * grid * n
    out = ctx.buffer(reserve=vertices * 14 * 4)
    records = frame["particles.buffer"]
    if pull:
        records.bind_to_storage_buffer(BINDINGS["PARTICLES_RECORDS"])
        particles.sorter.index.bind_to_storage_buffer(BINDINGS["PARTICLES_DRAW_ORDER"])
        vao = ctx.vertex_array(p, [])
    else:
        vao = ctx.vertex_array(p, [(records, "4f 4f", "in_position_radius", "in_color_alpha")],
                               index_buffer=particles.sorter.index)
    try:
        frame["hdr.fbo"].use()
        vao.transform(out, ctx.TRIANGLES if pull else ctx.POINTS, vertices=vertices if pull else n)
        assert ctx.error == "GL_NO_ERROR"
        return np.frombuffer(out.read(), np.float32).reshape(vertices, 14).copy()
    finally:
        vao.release()
        out.release()


def _grid_corners(grid: int) -> np.ndarray:
    """(6 grid^2, 2) offsets of the tessellated quad's triangles in draw order, in numpy: cell
    (i, j) row by row, its triangles (a, b, c) and (c, b, d), a = (i, j), b = (i, j + 1),
    c = (i + 1, j), d = (i + 1, j + 1); grid 1: the quad's strip (0 1 2), (2 1 3)."""
    if grid == 1:
        return np.array([(-1, -1), (1, -1), (-1, 1), (-1, 1), (1, -1), (1, 1)], np.float64)
    cell = [(0, 0), (0, 1), (1, 0), (1, 0), (0, 1), (1, 1)]
    pts = [(i + di, j + dj) for j in range(grid) for i in range(grid) for di, dj in cell]
    return np.array(pts, np.float64) / grid * 2.0 - 1.0


@pytest.mark.parametrize("grid", (1, 2, 4))
def test_both_paths_emit_the_same_vertices_in_the_same_order(ctx, make_renderer, default_scene, grid):
    """The geometry shader's strips, as transform feedback writes them (two triangles per quad,
    or per cell of psm.fetch=vertex's grid), against the pulled triangles: bit for bit, the
    shadow fetched at each vertex included, so the two draws rasterize the same triangles in the
    same (back-to-front) order. The corners are also checked against numpy."""
    r = make_renderer(default_scene, small_settings(default_scene))
    frame = r.render()
    strips, pulled = (_captured_vertices(ctx, r, frame, pull, grid) for pull in (False, True))
    differ = (strips.view(np.uint32) != pulled.view(np.uint32)).any(axis=1)
    assert strips.shape == pulled.shape and not differ.any(), f"{differ.sum()} of {len(differ)} vertices differ"
    n = frame.particles.count
    order = np.frombuffer(r.pass_named("particles").sorter.index.read(), np.uint32)[:n]
    rec = np.frombuffer(frame["particles.buffer"].read(), np.float32).reshape(-1, 8)[:n].astype(np.float64)
    corners = _grid_corners(grid)
    k = len(corners)
    view = np.asarray(frame.camera.view, np.float64)
    centre, radius = rec[order, None, :3], rec[order, None, 3:4]
    world = centre + radius * (corners[None, :, :1] * view[:3, 0] + corners[None, :, 1:] * view[:3, 1])
    got = pulled.reshape(n, k, 14)
    assert np.allclose(got[..., 4:6], np.broadcast_to(corners, (n, k, 2)), rtol=0, atol=1e-6)
    assert np.allclose(got[..., 6:9], world, rtol=0, atol=1e-5 * (1 + np.abs(world).max()))
    assert np.array_equal(got[..., 9:13], np.broadcast_to(rec[order, None, 4:8].astype(np.float32), (n, k, 4)))
    assert np.all((got[..., 13] >= 0) & (got[..., 13] <= 1))  # a shadow factor
    if grid > 1:  # the shadow varies across the quad, which is what the grid is for
        assert (got[..., 13].max(axis=1) > got[..., 13].min(axis=1)).any()
    assert ctx.error == "GL_NO_ERROR"


def _steady_calls(ctx, scene, **overrides) -> dict:
    """moderngl calls of one steady frame (after one that compiles and allocates)."""
    r = Renderer(ctx, scene, small_settings(scene, **{"render.size": (64, 36), **overrides}), timers=False)
    try:
        r.render()
        ctx.finish()
        before = BlockBuffer.total_bytes_written
        calls = frame_profile(r, ctx, 1)["gl_calls"]
        assert BlockBuffer.total_bytes_written == before  # no uniform block bytes either
    finally:
        r.release()
    assert ctx.error == "GL_NO_ERROR"
    return calls


@pytest.mark.parametrize("resolution,draws", (("full", 1), ("half", 2)))
def test_vertex_pulling_adds_no_uniform_writes_or_uploads(ctx, default_scene, resolution, draws):
    """Against the geometry path's steady frame, the pulled draw's only extra calls are the
    bindings of its two storage buffers, per draw (half-res: the off-screen draw and the edge
    re-draw): no Uniform.write and no buffer write beyond the geometry path's (whose steady
    frame makes no Uniform.write; its buffer writes are the frame's, e.g. the simulation's)."""
    over = {"particles.resolution": resolution, "particles.edge_refine": True}
    geometry = _steady_calls(ctx, default_scene, **over, **{"particles.expand": "geometry"})
    vertex = _steady_calls(ctx, default_scene, **over, **{"particles.expand": "vertex"})
    extra = {k: vertex.get(k, 0) - geometry.get(k, 0) for k in {*vertex, *geometry}}
    extra = {k: d for k, d in extra.items() if d}
    assert extra == {"Buffer.bind_to_storage_buffer": 2 * draws}, extra
    assert "Uniform.write" not in vertex, vertex


@pytest.mark.parametrize("short", ({particles_pass.GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS: 1},
                                   {particles_pass.GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS: BINDINGS["PARTICLES_DRAW_ORDER"]}),
                         ids=("vertex-blocks", "binding-points"))
def test_a_gpu_short_of_vertex_storage_blocks_is_refused_by_name(ctx, default_scene, monkeypatch, short):
    real = particles_pass.get_integer
    monkeypatch.setattr(particles_pass, "get_integer", lambda c, pname: short.get(pname, real(c, pname)))
    with pytest.raises(GpuError, match="GL_MAX_VERTEX_SHADER_STORAGE_BLOCKS.*particles.expand=geometry"):
        render_headless(ctx, default_scene, small_settings(default_scene, **{"particles.expand": "vertex"}))
    assert ctx.error == "GL_NO_ERROR"
    monkeypatch.undo()  # the GPU's own limits are enough here: the same settings render
    renderer, _ = render_headless(ctx, default_scene, small_settings(default_scene, **{"particles.expand": "vertex",
                                                                                         "particles.count": 16}))
    renderer.release()


def test_every_fetch_grid_fits_the_geometry_shader_of_any_gpu():
    """The strips of the largest psm.fetch_grid stay within GL 4.5's least
    GL_MAX_GEOMETRY_TOTAL_OUTPUT_COMPONENTS (1024, also NVIDIA's), counted from the shader's
    declared outputs and its max_vertices expression, so no GPU refuses a grid the schema offers
    (llvmpipe does not enforce the limit; NVIDIA fails the link)."""
    source = (ROOT / "shaders/scene/particle.geom").read_text()
    outputs = re.findall(r"^out (vec[234]|float) (\w+);", source, re.M)
    assert {n for _, n in outputs} == {"f_offset", "f_world", "f_color_alpha", "f_shadow"}
    components = 4 + sum(1 if t == "float" else int(t[-1]) for t, _ in outputs)  # + gl_Position
    assert components == 14
    expression = re.search(r"^#define MAX_VERTICES (\([^/]*\))", source, re.M).group(1)
    for grid in SCHEMA_BY_KEY["psm.fetch_grid"].choices:
        vertices = eval(expression, {"GRID": grid})  # the shader's own arithmetic on the grid
        assert vertices == 2 * (grid + 1) * grid and vertices * components <= 1024, (grid, vertices)


@pytest.mark.parametrize("resolution", ("full", "half"))
def test_the_tiled_blend_fetches_per_pixel_under_the_per_vertex_fetch(ctx, default_scene, resolution):
    """The tiled blend draws no tessellated quads, so with psm.fetch=vertex it fetches per pixel
    (as it ignores particles.expand): the same image as psm.fetch=pixel, byte for byte (the
    half-res edge re-draw, a raster draw, keeps the vertex fetch, so full res only is exact)."""
    images = {}
    for fetch in ("pixel", "vertex"):
        renderer, _ = render_headless(ctx, default_scene, small_settings(default_scene, **{
            "psm.fetch": fetch, "particles.blend": "tiled", "particles.resolution": resolution,
            "particles.edge_refine": False}))
        images[fetch] = renderer.read_color()
        renderer.release()
    assert ctx.error == "GL_NO_ERROR"
    assert np.array_equal(images["pixel"], images["vertex"])
