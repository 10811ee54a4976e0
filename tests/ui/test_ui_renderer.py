"""The moderngl Dear ImGui renderer (1.92 texture protocol) and the debug views, on the EGL
context: real draws read back and checked for content."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui  # noqa: E402

from conftest import small_settings  # noqa: E402

W, H = 320, 200


@pytest.fixture
def ui(ctx):
    from app.gpu.programs import ShaderLibrary
    from app.ui.imgui_renderer import ImguiRenderer

    context = imgui.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = imgui.ImVec2(W, H)
    io.delta_time = 1 / 60
    lib = ShaderLibrary(ctx)
    renderer = ImguiRenderer(ctx, lib)
    target = ctx.texture((W, H), 4)
    fbo = ctx.framebuffer([target])
    yield renderer, fbo
    renderer.release()
    # moderngl rebinds the bound framebuffer after creating one: never release it while bound.
    ctx.detect_framebuffer(0).use()
    fbo.release()
    target.release()
    lib.release()
    imgui.destroy_context(context)


def _read(fbo):
    return np.frombuffer(fbo.read(components=3), np.uint8).reshape(H, W, 3)[::-1]


def _frame(renderer, fbo, draw):
    imgui.new_frame()
    imgui.set_next_window_pos(imgui.ImVec2(10, 10))
    imgui.set_next_window_size(imgui.ImVec2(200, 150))
    imgui.begin("test")
    draw()
    imgui.end()
    imgui.render()
    fbo.clear(0.0, 0.0, 0.0, 1.0)
    renderer.render(imgui.get_draw_data(), fbo)


def test_window_text_and_user_image_are_drawn(ctx, ui):
    renderer, fbo = ui
    red = ctx.texture((4, 4), 4, data=bytes([255, 0, 0, 255]) * 16)
    try:
        def draw():
            imgui.text("hello psmlab")
            imgui.set_cursor_pos(imgui.ImVec2(20, 60))
            renderer.image(red, (50, 40))

        for _ in range(3):  # the first frames size the window and build the font atlas
            _frame(renderer, fbo, draw)
        img = _read(fbo)
    finally:
        red.release()
    # Every ImGui texture was created through the protocol and is in use.
    assert all(t.status == imgui.ImTextureStatus.ok for t in imgui.get_platform_io().textures)
    outside = img[170:, 250:]
    assert outside.max() == 0  # nothing drawn outside the ImGui window
    window = img[12:158, 12:208]
    assert window.mean() > 15  # the window background
    image = img[10 + 60 + 5:10 + 60 + 35, 10 + 20 + 5:10 + 20 + 45]
    assert (image[..., 0] > 240).all() and (image[..., 1:] < 15).all()
    title_row = img[12:28, 40:200]  # the title bar has text: bright glyph pixels on a dark bar
    assert title_row.max() > 180 and title_row.min() < 120


def test_new_glyphs_arrive_as_texture_updates(ctx, ui):
    renderer, fbo = ui
    _frame(renderer, fbo, lambda: imgui.text("a"))
    before = _read(fbo).copy()
    seen = []

    def big_text():
        imgui.push_font(None, 48.0)  # a new size: glyphs are rasterized into the atlas on demand
        imgui.text("WM")
        imgui.pop_font()
        seen.extend(t.status for t in imgui.get_platform_io().textures)

    for _ in range(2):
        _frame(renderer, fbo, big_text)
    after = _read(fbo)
    assert imgui.ImTextureStatus.want_updates in seen or imgui.ImTextureStatus.want_create in seen
    assert all(t.status == imgui.ImTextureStatus.ok for t in imgui.get_platform_io().textures)
    assert np.abs(after.astype(int) - before).sum() > 0
    assert (after[40:120, 20:120] > 200).sum() > 200  # large white glyphs


def test_buffers_grow_past_their_first_size_and_keep_drawing(ctx, ui):
    """9000 one-pixel rects: 36000 vertices and 54000 indices, over the first reserve of both
    buffers. Growing orphans each buffer (same GL object), so the one VAO keeps drawing them."""
    from app.ui.imgui_renderer import _INITIAL_VERTICES

    renderer, fbo = ui
    cols, rows, x0, y0 = 90, 100, 100, 50
    vbo_before, ibo_before = renderer._vbo.size, renderer._ibo.size
    vao_before = renderer._vertex_array()

    def many_rects():
        green = imgui.get_color_u32(imgui.ImVec4(0.0, 1.0, 0.0, 1.0))
        fg = imgui.get_foreground_draw_list()
        for j in range(rows):
            for i in range(cols):
                fg.add_rect_filled(imgui.ImVec2(x0 + i, y0 + j), imgui.ImVec2(x0 + i + 1, y0 + j + 1), green)

    for _ in range(2):
        _frame(renderer, fbo, many_rects)
    img = _read(fbo).astype(int)
    assert cols * rows * 4 > _INITIAL_VERTICES and cols * rows * 6 > _INITIAL_VERTICES * 3
    assert renderer._vbo.size > vbo_before and renderer._ibo.size > ibo_before
    assert renderer._vertex_array() is vao_before  # same buffers: no rebuild was needed
    block = img[y0:y0 + rows, x0:x0 + cols]
    assert (block[..., 1] > 250).all() and (block[..., 0] < 5).all() and (block[..., 2] < 5).all()
    assert (img[y0 + rows:, :, 1] > 250).sum() == 0  # nothing green below the block


def test_unknown_texture_is_refused(ctx, ui):
    renderer, fbo = ui

    def stray():
        imgui.image(imgui.ImTextureRef(987654), imgui.ImVec2(10, 10))

    with pytest.raises(RuntimeError, match="987654"):
        for _ in range(2):  # a window without a set size is hidden on its first frame
            _frame(renderer, fbo, stray)


@pytest.fixture
def rendered_frame(make_renderer, default_scene):
    s = small_settings(default_scene, **{"psm.keep_local": True, "ssao.interleave": 4, "render.animate": False})
    r = make_renderer(default_scene, s)
    return r, r.render()


def _view_pixels(tex):
    w, h = tex.size
    return np.frombuffer(tex.read(), np.uint8).reshape(h, w, 4)[..., :3]


def test_every_debug_view_draws_its_resource(ctx, rendered_frame, make_renderer, default_scene):
    from app.ui.debug_views import VIEWS, DebugView

    renderer, frame = rendered_frame
    images = {}
    for spec in VIEWS:
        if {k: v for k, v, *_ in spec.requires}.get("psm.mode", "psm") != "psm":
            continue  # another technique's map: tests/shadows/test_depth_map.py renders those views
        if spec.name == "particles.diff":
            continue  # zero on this frame's reference path by design: tests/particles/test_particles_diff_view.py
        view = DebugView(ctx, renderer.shaders, spec)
        try:
            if spec.missing(frame.settings):  # a path this frame does not take: a frame that does
                s = frame.settings.copy()
                s.update(spec.missing(frame.settings))
                img = view.render(make_renderer(default_scene, s).render())
            else:
                img = view.render(frame)
            assert img is not None, f"{spec.name}: {view.status}"
            px = _view_pixels(img).astype(np.int16)
            assert px.std() > 2.0, f"{spec.name} is flat"
            images[spec.name] = px
            assert view.legend is not None
            legend = _view_pixels(view.legend)[0].astype(int)
            if spec.colormap == "diverging":  # two colours apart, white at mid-scale
                assert legend[128].min() > 240 and np.abs(legend[0] - legend[-1]).max() > 150
            else:
                assert legend[0].sum() < legend[-1].sum()  # the scale runs low to high
        finally:
            view.release()
    names = list(images)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if images[a].shape == images[b].shape:
                assert np.abs(images[a] - images[b]).mean() > 2.0, f"{a} and {b} look the same"


def test_psm_slices_and_tiles(ctx, rendered_frame):
    from app.ui.debug_views import DebugView, grid_for, view_spec

    renderer, frame = rendered_frame
    view = DebugView(ctx, renderer.shaders, view_spec("psm.transmittance"))
    try:
        view.render(frame)
        assert view.slice_count == frame.settings["psm.depth"] and view.slice == view.slice_count - 1
        far = _view_pixels(view.image).astype(int)
        view.slice = 0
        view.render(frame)
        near = _view_pixels(view.image).astype(int)
        # Nearest the light almost nothing is in shadow yet; after the whole volume much is.
        assert near.mean() > far.mean() + 10
    finally:
        view.release()
    assert grid_for(4) == (2, 2) and grid_for(16) == (4, 4) and grid_for(5) == (3, 2)
    tiled = DebugView(ctx, renderer.shaders, view_spec("ssao.ao_layers"))
    try:
        img = tiled.render(frame)
        layers = frame["ssao.ao_layers"]
        assert img.size == (layers.size[0] * 4, layers.size[1] * 4)
    finally:
        tiled.release()


def test_absent_resources_are_named_not_drawn(ctx, make_renderer, default_scene):
    from app.ui.debug_views import VIEWS, DebugView

    s = small_settings(default_scene, **{"psm.mode": "off", "ssao.enabled": False})
    r = make_renderer(default_scene, s)
    frame = r.render()
    for spec in VIEWS:
        if not spec.requires:
            continue
        view = DebugView(ctx, r.shaders, spec)
        try:
            assert view.render(frame) is None, spec.name
            key = spec.requires[0][0]
            assert key in view.status or "neutral default" in view.status, view.status
        finally:
            view.release()


def test_ssao_diff_is_the_difference_to_a_full_res_run(ctx, rendered_frame):
    from dataclasses import replace

    from app.ssao.params import SsaoParams
    from app.ssao.passes import SsaoPass
    from app.ui.debug_views import DebugView, view_spec

    renderer, frame = rendered_frame
    view = DebugView(ctx, renderer.shaders, view_spec("ssao.diff"))
    ssao = SsaoPass(ctx, renderer.shaders)
    try:
        shown = _view_pixels(view.render(frame)).astype(int)
        current = np.frombuffer(frame["ao"].read(), np.float16).astype(np.float32)
        params = replace(SsaoParams.from_settings(frame.settings), interleave=1)
        full = np.frombuffer(ssao.run(frame, params, timed=False).read(), np.float16).astype(np.float32)
    finally:
        ssao.release()
        view.release()
    diff = (current - full).reshape(shown.shape[:2])
    assert np.abs(diff).max() > 0.02  # 4x4 interleaved differs from full-res somewhere
    # Darker than full-res (negative) is blue, lighter is red, equal is white.
    neg, pos, same = diff < -0.03, diff > 0.03, diff == 0.0
    assert neg.any() and pos.any()
    assert (shown[neg][:, 2] > shown[neg][:, 0] + 20).all()
    assert (shown[pos][:, 0] > shown[pos][:, 2] + 20).all()
    assert (shown[same] > 250).all()


def test_receiver_transmittance_follows_the_particle_shadow(ctx, make_renderer, default_scene, rendered_frame):
    from app.ui.debug_views import DebugView, view_spec

    renderer, frame = rendered_frame
    view = DebugView(ctx, renderer.shaders, view_spec("receivers.transmittance"))
    try:
        shadowed = _view_pixels(view.render(frame)).astype(int)
        receivers = np.frombuffer(frame["gbuffer.position"].read(), np.float32).reshape(*shadowed.shape[:2], 4)[..., 3] > 0
        # Heat scale: white where unshadowed, dark in the plume's shadow, never on the sky colour.
        assert (shadowed[receivers].min(axis=1) > 250).mean() > 0.3
        assert (shadowed[receivers].max(axis=1) < 100).sum() > 20
        off = make_renderer(default_scene, small_settings(default_scene, **{"psm.mode": "off", "render.animate": False}))
        assert view.render(off.render()) is None and "psm.mode" in view.status
    finally:
        view.release()


def test_sampling_grid_marks_sit_on_the_kernel_texels(ctx, ui, rendered_frame):
    from app.ssao.kernel import inside_image, sample_texels
    from app.ui.debug_views import DebugView, view_spec
    from app.ui.sampling_grid import (MODE_COLORS, model_region, screen_to_texel, texel_to_screen, warp_pixels,
                                      warp_region)

    # The geometry: texel centres of a 64x32 texture shown at 2x in a rect at (10, 20); GL y is up.
    rect = (10.0, 20.0, 128.0, 64.0)
    assert np.allclose(texel_to_screen([[0, 0], [63, 31], [5, 7]], (64, 32), rect),
                       [[11.0, 83.0], [137.0, 21.0], [21.0, 69.0]])
    for t in ((0, 0), (63, 31), (5, 7)):
        assert screen_to_texel(texel_to_screen(t, (64, 32), rect), (64, 32), rect) == t
    assert screen_to_texel((5.0, 30.0), (64, 32), rect) is None
    # A warp is 8x4 pixels of its draw's grid, inside the image; the model regions too.
    assert warp_pixels(3, 5, 1, (64, 32)).tolist()[:2] == [[3, 5], [4, 5]]
    w4 = warp_pixels(62, 30, 4, (64, 32))
    assert len(w4) == 32 and (w4 % 4 == (2, 2)).all() and inside_image(w4, (64, 32)).all()
    assert warp_region(62, 30, 4, (64, 32)) == (32, 16, 32, 16)
    assert model_region(2, 2, (320, 200)) == (0, 0, 128, 128)

    renderer, frame = rendered_frame
    view = DebugView(ctx, renderer.shaders, view_spec("sampling_grid"))
    target, fbo = ui
    size = tuple(frame.size)
    try:
        view.render(frame)
        grid = view.overlay
        grid.pick((60, 50))
        grid.update(size, frame.settings)
        s = frame.settings
        for n in (1, 2, 4):
            expect = sample_texels(60, 50, n, s["ssao.radius_px"], s["ssao.samples"], size, s["ssao.jitter_tile"])
            assert np.array_equal(grid.kernels[n], expect)
        if grid.fit is None:  # no kept fit of the cache model that predicts: no hit rates at all
            assert not grid.warp_rates and not grid.region_rates
        from app.ssao.cache_fit import CacheFit
        grid.fit = CacheFit("test GPU", 0.95, 0.5, 54, (8, 4), (8, 4), 4, 0.01, 0.001, 0.01, 128)
        grid._model_key = None
        grid.update(size, frame.settings)
        assert set(grid.warp_rates) == set(grid.region_rates) == {1, 2, 4}
        assert all(0.0 <= r <= 1.0 for r in (*grid.warp_rates.values(), *grid.region_rates.values()))
        # Draw the marks over a black screen, the image filling it: the 2x2 kernel's cyan dots
        # are where texel_to_screen puts the texels sample_texels names.
        screen_rect = (0.0, 0.0, float(W), float(H))
        grid.warp = grid.warp[:0]  # only the kernels, so no warp mark covers a dot
        imgui.new_frame()
        grid.draw(imgui.get_background_draw_list(), screen_rect)
        imgui.render()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        target.render(imgui.get_draw_data(), fbo)
        img = _read(fbo).astype(int)
    finally:
        view.release()
    texels = grid.kernels[2][inside_image(grid.kernels[2], size)]
    assert len(texels) >= 4
    cyan = np.array(MODE_COLORS[2])
    hits = 0
    for sx, sy in texel_to_screen(texels, size, screen_rect):
        patch = img[int(sy) - 1:int(sy) + 2, int(sx) - 1:int(sx) + 2].reshape(-1, 3)
        hits += (np.abs(patch - cyan).max(axis=1) < 40).any()
    assert hits >= 0.9 * len(texels), f"{hits} of {len(texels)} 2x2 kernel texels carry a cyan mark"
    # And nothing cyan far from every mark.
    yy, xx = np.nonzero((np.abs(img - cyan).max(axis=2) < 40))
    marks = texel_to_screen(texels, size, screen_rect)
    far = np.min(np.hypot(xx[:, None] - marks[None, :, 0], yy[:, None] - marks[None, :, 1]), axis=1) > 5
    assert not far.any()


def test_the_layer_views_ask_for_exactly_the_settings_under_which_their_arrays_are_written(make_renderer, default_scene):
    """What the SSAO pass really writes decides: over interleave x path x layer fetch x fused, a
    layer view's missing() is empty exactly when its resource is in the frame (2x2 serves as well
    as 4x4), and names the setting that keeps it away otherwise."""
    import itertools

    from app.ui.debug_views import view_spec

    specs = [view_spec("ssao.depth_layers"), view_spec("ssao.ao_layers")]
    for interleave, path, fetch, fused in itertools.product((1, 2, 4), ("raster", "compute"), ("texture", "buffer"),
                                                            (False, True)):
        s = small_settings(default_scene, **{"ssao.interleave": interleave, "ssao.path": path, "ssao.layer_fetch": fetch,
                                             "ssao.fused_interleave": fused, "psm.mode": "off", "particles.count": 0,
                                             "render.size": (64, 40)})
        frame = make_renderer(default_scene, s).render()
        for spec in specs:
            written = spec.resource in frame.resources
            assert (spec.missing(s) == {}) == written, (spec.name, interleave, path, fetch, fused, spec.missing(s))
            if not written and interleave > 1:
                assert set(spec.missing(s)) <= {"ssao.layer_fetch", "ssao.fused_interleave"}, spec.missing(s)


def test_the_receivers_view_names_every_technique_that_casts_a_shadow(ctx, make_renderer, default_scene):
    from app.shadows.technique import techniques
    from app.ui.debug_views import DebugView, view_spec

    r = make_renderer(default_scene, small_settings(default_scene, **{"psm.mode": "off"}))
    view = DebugView(ctx, r.shaders, view_spec("receivers.transmittance"))
    try:
        assert view.render(r.render()) is None
        for mode in techniques():
            assert (f" {mode} " in f" {view.status} ".replace(" or ", "  ")) == (mode != "off"), (mode, view.status)
    finally:
        view.release()
