"""The presets section never replaces a file at one click: "save" over an existing preset asks
("overwrite NAME.toml?"), only that second click writes (atomically), and loading a shipped
preset names a copy. Driven through Dear ImGui with mouse events, without a window."""
from __future__ import annotations

import os
import shutil

import pytest

imgui_bundle = pytest.importorskip("imgui_bundle")
from imgui_bundle import imgui  # noqa: E402

import app.ui.presets_panel as presets_module  # noqa: E402
from app import PRESET_DIR  # noqa: E402
from app.errors import PsmlabError  # noqa: E402
from app.scene import scene_settings  # noqa: E402
from app.settings import load_preset  # noqa: E402
from app.ui.presets_panel import SHIPPED_PRESETS, PresetExists, PresetsPanel, name_after_loading  # noqa: E402
from test_ui_panels import imgui_frame, scene  # noqa: F401 (fixtures)


class Clicker:
    """Draws ``draw`` in a window each frame; clicks a button by its label with mouse events."""

    def __init__(self, monkeypatch, draw):
        self.draw = draw
        self.rects: dict[str, tuple] = {}
        real = imgui.button

        def button(label, *args, **kwargs):
            pressed = real(label, *args, **kwargs)
            lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            self.rects[label] = ((lo.x + hi.x) / 2, (lo.y + hi.y) / 2)
            return pressed

        monkeypatch.setattr(imgui, "button", button)

    def frame(self):
        self.rects = {}
        imgui.new_frame()
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(420, 600))
        imgui.begin("psmlab")
        self.draw()
        imgui.end()
        imgui.render()

    def click(self, label: str):
        self.frame()
        assert label in self.rects, f"no button {label!r} drawn: {sorted(self.rects)}"
        io = imgui.get_io()
        io.add_mouse_pos_event(*self.rects[label])
        self.frame()
        io.add_mouse_button_event(0, True)
        self.frame()
        io.add_mouse_button_event(0, False)
        self.frame()  # the button reports the click on release
        io.add_mouse_pos_event(-1000.0, -1000.0)
        self.frame()


def _panel_and_clicker(folder, name, settings, scene, monkeypatch):
    panel = PresetsPanel(folder=folder)
    panel.name = name
    current = {"settings": settings}
    clicker = Clicker(monkeypatch, lambda: panel.draw(current["settings"], scene, keep_size=False))
    return panel, clicker, current


def test_save_over_an_existing_preset_asks_and_only_the_confirmation_writes(imgui_frame, tmp_path, scene, monkeypatch):
    s = scene_settings(scene)
    panel, clicker, current = _panel_and_clicker(tmp_path, "tuned", s, scene, monkeypatch)
    clicker.click("save")  # a new name: written at once
    path = tmp_path / "tuned.toml"
    assert path.exists() and panel.pending is None and panel.load(path, s, scene, keep_size=False) == s
    before = path.read_bytes()
    changed = s.copy()
    changed.set("psm.resolution", 128)
    current["settings"] = changed
    clicker.click("save")
    assert path.read_bytes() == before  # one click on "save" did not replace it
    assert panel.pending == path and "overwrite tuned.toml?" in clicker.rects
    clicker.click("cancel")
    assert panel.pending is None and path.read_bytes() == before
    clicker.click("save")
    clicker.click("overwrite tuned.toml?")
    assert path.read_bytes() != before and load_preset(path, s)["psm.resolution"] == 128
    assert [p.name for p in tmp_path.iterdir()] == ["tuned.toml"] and panel.pending is None


def test_a_confirmation_is_for_the_file_it_asked_about(tmp_path, scene):
    s = scene_settings(scene)
    (tmp_path / "a.toml").write_text("[psm]\nresolution = 64\n")
    (tmp_path / "b.toml").write_text("[psm]\nresolution = 64\n")
    panel = PresetsPanel(folder=tmp_path)
    panel.name = "a"
    with pytest.raises(PresetExists):
        panel.save(s)
    panel.click_save(s)
    assert panel.pending == tmp_path / "a.toml"
    panel.name = "b"  # renamed before confirming: b.toml was never asked about
    panel.click_overwrite(s)
    assert (tmp_path / "a.toml").read_text() == (tmp_path / "b.toml").read_text() == "[psm]\nresolution = 64\n"


def test_a_confirmed_overwrite_is_atomic(tmp_path, scene, monkeypatch):
    s = scene_settings(scene)
    path = tmp_path / "p.toml"
    path.write_text("[psm]\nresolution = 64\n")
    before = path.read_bytes()
    inode = path.stat().st_ino
    panel = PresetsPanel(folder=tmp_path)
    panel.name = "p"
    panel.click_save(s)
    real_fsync = os.fsync

    def disk_full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)
    panel.click_overwrite(s)  # the write fails half way: the old file stays whole
    assert "No space left" in panel.error and path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.toml"]
    monkeypatch.setattr(os, "fsync", real_fsync)
    panel.click_save(s)
    panel.click_overwrite(s)
    assert panel.error is None and panel.load(path, s, scene, keep_size=False) == s
    assert path.stat().st_ino != inode  # a new file renamed over the old one, not the old one rewritten


def test_loading_a_shipped_preset_names_a_copy_and_save_never_replaces_it(imgui_frame, tmp_path, scene, monkeypatch):
    assert {p.stem for p in PRESET_DIR.glob("*.toml")} >= set(SHIPPED_PRESETS)
    assert PresetsPanel(current=str(PRESET_DIR / "fast.toml")).name == "fast-copy"  # --preset assets/presets/fast.toml
    # The shipped presets, copied: the panel sees the copy's folder as the shipped one.
    shipped = tmp_path / "presets"
    shutil.copytree(PRESET_DIR, shipped)
    monkeypatch.setattr(presets_module, "PRESET_DIR", shipped)
    assert name_after_loading(shipped / "fast.toml") == "fast-copy"
    assert name_after_loading(tmp_path / "fast.toml") == "fast"  # not a shipped one: its own name
    before = {p.name: p.read_bytes() for p in shipped.iterdir()}
    s = scene_settings(scene)
    panel, clicker, _ = _panel_and_clicker(shipped, "my_preset", s, scene, monkeypatch)
    clicker.click("load fast")
    assert panel.name == "fast-copy" and panel.error is None
    clicker.click("save")
    assert (shipped / "fast-copy.toml").exists()
    panel.name = "fast"  # typed by hand: still asks
    clicker.click("save")
    assert panel.pending == shipped / "fast.toml"
    assert {p.name: p.read_bytes() for p in shipped.iterdir() if p.name != "fast-copy.toml"} == before


def test_bad_names_are_refused_before_any_file_is_looked_at(tmp_path, scene):
    panel = PresetsPanel(folder=tmp_path)
    panel.name = "///"
    with pytest.raises(PsmlabError, match="preset name"):
        panel.target()
    panel.click_save(scene_settings(scene))
    assert "preset name" in panel.error and panel.pending is None and not list(tmp_path.iterdir())
