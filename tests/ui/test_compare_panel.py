"""The compare section's B settings (app/ui/compare_panel.py): B always renders at A's size
(app/compare.py Compare.render_b), so B's panel shows that note where A's has its size picker."""
from __future__ import annotations

import pytest

imgui_bundle = pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui  # noqa: E402

from app.ui.compare_mode import CompareMode  # noqa: E402
from app.ui.compare_panel import B_SIZE_NOTE, ComparePanel  # noqa: E402
from app.ui.presets_panel import PresetsPanel  # noqa: E402
from conftest import small_settings  # noqa: E402
from test_ui_panels import imgui_frame  # noqa: F401 (a fixture)


def test_b_settings_say_b_renders_at_a_size_instead_of_a_size_picker(ctx, default_scene, make_renderer, imgui_frame,
                                                                     tmp_path, monkeypatch):
    a = make_renderer(default_scene, small_settings(default_scene))
    mode = CompareMode(ctx)
    b = a.settings.copy()
    b.set("render.size", (96, 64))
    mode.start(a, default_scene, b)
    try:
        a.render()
        mode.render(a.last_frame.time, 0.0)
        assert mode.cmp.b.last_frame.size == a.last_frame.size == (192, 108)  # B's own size is not used
        drawn = {"combo": [], "text_disabled": []}
        for name, seen in drawn.items():
            real = getattr(imgui, name)
            monkeypatch.setattr(imgui, name, lambda label, *args, _real=real, _seen=seen, **kw:
                                (_seen.append(label), _real(label, *args, **kw))[1])
        for name in ("tree_node", "collapsing_header"):  # every section open
            real = getattr(imgui, name)

            def opened(label, *args, _real=real, **kw):
                imgui.set_next_item_open(True, imgui.Cond_.always)
                return _real(label, *args, **kw)

            monkeypatch.setattr(imgui, name, opened)
        panel = ComparePanel(PresetsPanel(folder=tmp_path))
        for _ in range(2):
            imgui.new_frame()
            imgui.begin("psmlab")
            ev = panel.draw(mode, a.settings, default_scene, (640, 400), keep_size=True)
            imgui.end()
            imgui.render()
        assert ev.b_settings is None
        b_panel = panel.settings_panel
        assert "render.exposure" in b_panel.drawn_keys  # B's Render settings were drawn ...
        assert "render.size" not in b_panel.drawn_keys  # ... without a size control
        assert not any(label.split("##")[0] == "size" for label in drawn["combo"]), drawn["combo"]
        assert any(B_SIZE_NOTE in t for t in drawn["text_disabled"]), drawn["text_disabled"]
    finally:
        mode.stop()
