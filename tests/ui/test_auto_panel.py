"""The panel's "How it is computed (auto paths)" section lists what auto chose on this GPU, with the
times that decided it, and says once that `psmlab calibrate` would measure a GPU without a profile."""
from __future__ import annotations

import pytest

imgui_bundle = pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui  # noqa: E402

from app.profile import PATH_KEYS, Choice, DeviceProfile, Resolution  # noqa: E402
from app.settings import Settings  # noqa: E402


from test_ui_panels import imgui_frame as imgui_context  # noqa: E402,F401 (a fixture)


def _draw(panel, settings, monkeypatch, scene):
    import app.ui.panels as panels

    said = []
    real = panels.text_disabled_wrapped

    def record(text, *a, **k):
        said.append(text)
        return real(text, *a, **k)

    monkeypatch.setattr(panels, "text_disabled_wrapped", record)
    imgui.new_frame()
    imgui.begin("psmlab")
    panel.draw(settings, scene, open_all=True)
    imgui.end()
    imgui.render()
    return said


def test_the_path_section_lists_what_auto_chose(imgui_context, monkeypatch, default_scene, make_renderer, ctx):
    from app.ui.panels import SettingsPanel
    from tests.conftest import small_settings

    r = make_renderer(default_scene, small_settings(default_scene))
    panel = SettingsPanel()
    panel.auto_info = (r.auto_choices(), r.resolution)
    said = _draw(panel, r.settings, monkeypatch, default_scene)
    assert {pk.key for pk in PATH_KEYS} <= panel.drawn_keys
    for key, (value, origin) in r.auto_choices().items():
        shown = str(value).lower() if isinstance(value, bool) else str(value)
        assert any(line.strip() .startswith(f"auto -> {shown} ({origin})") for line in said), (key, said)
    # a pinned key is no longer auto: no "auto ->" line for it
    pinned = r.settings.copy()
    pinned.set("psm.voxelize", "binned")
    r.settings = pinned
    panel.auto_info = (r.auto_choices(), r.resolution)
    assert "psm.voxelize" not in panel.auto_info[0]
    said = _draw(panel, pinned, monkeypatch, default_scene)
    assert sum(line.strip().startswith("auto ->") for line in said) == len(PATH_KEYS) - 1


def test_the_measured_times_are_shown_and_an_unmeasured_gpu_is_told_once(imgui_context, monkeypatch, default_scene):
    from app.ui.panels import SettingsPanel

    prof = DeviceProfile("Some Shipped GPU", date="2026-01-01")
    prof.choices["render.composite_path"] = Choice("compute", "test", {"fragment": 1.125, "compute": 0.053})
    panel = SettingsPanel()
    panel.auto_info = ({"render.composite_path": ("compute", "kind")}, Resolution("An Unmeasured GPU", prof, "kind"))
    said = _draw(panel, Settings(), monkeypatch, default_scene)
    assert any("auto -> compute (kind); measured: fragment 1.125, compute 0.053 ms" in line for line in said), said
    notice = [line for line in said if "psmlab calibrate" in line and "An Unmeasured GPU" in line]
    assert notice  # the notice above the section, and the section's own line
    panel.notice_dismissed = True  # its "ok" button
    said = _draw(panel, Settings(), monkeypatch, default_scene)
    assert len([line for line in said if "psmlab calibrate" in line]) == len(notice) - 1
