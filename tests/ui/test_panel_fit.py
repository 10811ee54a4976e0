"""The panel at its default width (420 px) draws nothing past its right edge: every section open,
compare mode off and on (split, diff, errors computed), every debug view picked, the settings
with every override on. Prose wraps, long labels fit, button rows flow onto the next line.
Drawn by the real PanelLayout on the EGL context, its items checked while they draw
(tests/ui/panel_bounds.py)."""
from __future__ import annotations

import pytest

imgui_bundle = pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui, implot  # noqa: E402

from app.settings import SCHEMA  # noqa: E402
from app.ui.panels import scene_value  # noqa: E402
from conftest import small_settings  # noqa: E402
from panel_bounds import PanelBounds  # noqa: E402

LONG_MESSAGE = "screenshot saved: /home/someone/projects/psmlab/screenshots/psmlab-20250101-120000.png"


@pytest.fixture
def panel_env(ctx, default_scene, make_renderer):
    """(layout, renderer, compare mode, ui) on an ImGui context without a window."""
    from app.ui.compare_mode import CompareMode
    from app.ui.debug_views import VIEWS, DebugView
    from app.ui.imgui_renderer import ImguiRenderer
    from app.ui.layout import PanelLayout

    r = make_renderer(default_scene, small_settings(default_scene, **{"psm.format": "optical_depth"}))
    context = imgui.create_context()
    plot = implot.create_context()
    imgui.get_io().set_ini_filename(None)
    ui = ImguiRenderer(ctx, r.shaders)
    views = {spec.name: DebugView(ctx, r.shaders, spec) for spec in VIEWS}
    mode = CompareMode(ctx)
    layout = PanelLayout(views)
    r.render()
    for _ in range(3):
        layout.timings_panel.record(r.timings(), 1.0)
    yield layout, r, mode, ui
    mode.stop()
    for v in views.values():
        v.release()
    ui.release()
    implot.destroy_context(plot)
    imgui.destroy_context(context)
    ctx.detect_framebuffer(0).use()


def _draw(layout, r, mode, ui, settings, size, bounds, frames=3):
    from app.ui.layout import PanelInputs

    io = imgui.get_io()
    io.display_size = imgui.ImVec2(*size)
    io.delta_time = 1 / 60
    inputs = PanelInputs(r.scene, 12.5, settings, ["a refused change: " + "psm.resolution " * 12], [LONG_MESSAGE],
                         r.timings(), size, size, mode, r.last_frame.stats)
    for i in range(frames):
        bounds.checking = i == frames - 1  # the size and the scrollbar settle in the first frames
        imgui.new_frame()
        layout.ray_panel.open = True
        layout.draw(ui, inputs, None, None, (0.0, 0.0, 1.0, 1.0))
        imgui.render()
    bounds.checking = False


@pytest.mark.parametrize("size", [(960, 540), (1280, 720), (1920, 1080)])
def test_every_section_open_draws_nothing_past_the_panel_edge(panel_env, default_scene, monkeypatch, size):
    from app.ui.layout import panel_width_px
    from app.ui.ray_plot import RayCurve

    layout, r, mode, ui = panel_env
    bounds = PanelBounds(monkeypatch)
    a = r.settings
    layout.ray_panel.open = True
    layout.ray_panel.update(r, now_s=0.0)
    assert isinstance(layout.ray_panel.curve, RayCurve), layout.ray_panel.curve  # the curve's line is drawn
    views = layout.views_panel.views
    views["psm.transmittance"].render(r.last_frame)
    assert views["psm.transmittance"].slice_count > 1 and views["psm.transmittance"].legend is not None
    for name in views:  # every view's doc, status and "enable: ..." button
        layout.views_panel.active = name
        _draw(layout, r, mode, ui, a, size, bounds, frames=3 if name == next(iter(views)) else 1)
    layout.views_panel.active = "psm.transmittance"
    _draw(layout, r, mode, ui, a, size, bounds)  # compare off: "compare: B from A / B from <preset>" row
    overridden = a.copy()  # every override on: the inner controls draw, not the scene's values
    overridden.update({s.key: scene_value(default_scene, s.key) for s in SCHEMA if s.nullable})
    mode.start(r, default_scene, a)
    r.render()
    mode.render(r.last_frame.time, 0.0)
    mode.ask_errors()
    while mode.progress is not None:
        mode.step_errors()
    r.camera.yaw_deg += 5.0  # "errors below are for an earlier state ..."
    assert mode.last_errors is not None and not mode.errors_current()
    for m, a_side, b_side in (("split", overridden, a), ("diff", a, overridden), ("flicker", a, a)):
        mode.mode = m
        assert mode.set_b(b_side), mode.error
        _draw(layout, r, mode, ui, a_side, size, bounds)
    w = imgui.internal.find_window_by_name("psmlab")
    assert w.size.x == panel_width_px(size[0])  # the default width, as drawn
    assert not bounds.overflows, "\n".join(dict.fromkeys(bounds.overflows))


def test_the_check_sees_an_item_past_the_edge(panel_env, monkeypatch):
    """The check above can fail: a long line of text in the panel is seen."""
    layout, r, mode, ui = panel_env
    bounds = PanelBounds(monkeypatch)
    real = layout._draw_sections

    def with_a_long_line(*args):
        real(*args)
        imgui.text("x" * 80)

    monkeypatch.setattr(layout, "_draw_sections", with_a_long_line)
    _draw(layout, r, mode, ui, r.settings, (1280, 720), bounds)
    assert any("text('xxxx" in o for o in bounds.overflows), bounds.overflows
