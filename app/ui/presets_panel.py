"""The panel's "Presets" section: load a preset over the scene's settings, save all settings as
one (atomic writes, via app.settings).

Saving never replaces a file at one click: when the name's file exists, "save" asks first
(an "overwrite NAME.toml?" button, and "cancel"), and only that second click writes. Loading a
shipped preset (assets/presets: SHIPPED_PRESETS), or starting with one, puts a new name in the
field ("fast-copy"), so the shipped files are not what "save" aims at.
"""
from __future__ import annotations

import time
from pathlib import Path

from imgui_bundle import imgui

from app import PRESET_DIR
from app.errors import PsmlabError
from app.scene import Scene, scene_settings
from app.settings import Settings, load_preset, save_preset
from app.ui.fit import ButtonRow, input_with_button, text_disabled_wrapped
from app.ui.panels import OK_COLOR, error_text

SHIPPED_PRESETS = ("balanced", "fast", "quality")  # assets/presets/*.toml, part of the project
COPY_SUFFIX = "-copy"


class PresetExists(PsmlabError):
    """A save aimed at an existing preset file without overwrite=True."""

    def __init__(self, path: Path):
        super().__init__(f"{path} exists: overwrite it?")
        self.path = path


def is_shipped(path) -> bool:
    path = Path(path)
    return path.stem in SHIPPED_PRESETS and path.resolve().parent == PRESET_DIR.resolve()


def name_after_loading(path) -> str:
    """The name field's text after loading ``path``: a shipped preset's gets COPY_SUFFIX."""
    stem = Path(path).stem
    return stem + COPY_SUFFIX if is_shipped(path) else stem


class PresetsPanel:
    def __init__(self, folder: Path = PRESET_DIR, current: str | None = None):
        self.folder = Path(folder)
        self.name = name_after_loading(current) if current else "my_preset"
        self.message: str | None = None
        self.error: str | None = None
        self.pending: Path | None = None  # an existing file "save" asked to overwrite, not yet confirmed

    def presets(self) -> list[Path]:
        return sorted(self.folder.glob("*.toml")) if self.folder.is_dir() else []

    def load(self, path, settings: Settings, scene: Scene, keep_size: bool) -> Settings:
        """The preset over the scene's settings; an invalid preset raises and changes nothing."""
        out = load_preset(path, scene_settings(scene))
        if keep_size:
            out.set("render.size", settings["render.size"])
        return out

    def target(self) -> Path:
        """The file the name field names (always in the presets folder)."""
        stem = "".join(c for c in self.name.strip() if c.isalnum() or c in "-_.")
        if not stem:
            raise PsmlabError(f"preset name {self.name!r} is not allowed: use letters, digits, '-', '_' or '.'")
        return self.folder / f"{stem}.toml"

    def save(self, settings: Settings, overwrite: bool = False) -> Path:
        """Write the preset atomically; PresetExists (nothing written) if its file exists and
        ``overwrite`` is False."""
        path = self.target()
        if path.exists() and not overwrite:
            raise PresetExists(path)
        return save_preset(settings, path, header=f"psmlab preset '{path.stem}', saved {time.strftime('%Y-%m-%d %H:%M')}")

    def click_save(self, settings: Settings) -> None:
        """What "save" does: write a new file, or ask before replacing an existing one."""
        self._write(settings, overwrite=False)

    def click_overwrite(self, settings: Settings) -> None:
        """What "overwrite NAME.toml?" does: replace the file that "save" asked about (only if
        the name still names it)."""
        pending, self.pending = self.pending, None
        try:
            if pending is not None and self.target() == pending:
                self._write(settings, overwrite=True)
        except PsmlabError as exc:
            self.message, self.error = None, str(exc)

    def _write(self, settings: Settings, overwrite: bool) -> None:
        try:
            self.message, self.error = f"saved {self.save(settings, overwrite)}", None
        except PresetExists as exc:
            self.pending, self.message, self.error = exc.path, None, None
        except PsmlabError as exc:
            self.message, self.error = None, str(exc)

    def draw(self, settings: Settings, scene: Scene, keep_size: bool) -> Settings | None:
        new = None
        row = ButtonRow()
        for path in self.presets():
            if row.button(f"load {path.stem}"):
                try:
                    new = self.load(path, settings, scene, keep_size)
                    self.name, self.pending = name_after_loading(path), None
                    self.message, self.error = f"loaded {path}", None
                except PsmlabError as exc:
                    self.message, self.error = None, str(exc)
        self.name, clicked = input_with_button("name", self.name, "save")
        if clicked:
            self.click_save(settings)
        self._draw_confirm(settings)
        if self.error:
            error_text(self.error)
            imgui.text_disabled("(the current settings are kept)")
        elif self.message:
            imgui.push_text_wrap_pos(0.0)
            imgui.text_colored(OK_COLOR, self.message)
            imgui.pop_text_wrap_pos()
        return new

    def _draw_confirm(self, settings: Settings) -> None:
        if self.pending is None:
            return
        try:
            if self.target() != self.pending:  # the name changed: not what was asked about
                self.pending = None
                return
        except PsmlabError:
            self.pending = None
            return
        shipped = " (shipped with psmlab)" if is_shipped(self.pending) else ""
        text_disabled_wrapped(f"{self.pending.name} exists{shipped}: replace it with the current settings?")
        row = ButtonRow()
        overwrite = row.button(f"overwrite {self.pending.name}?")
        cancel = row.button("cancel")
        if overwrite:
            self.click_overwrite(settings)
        elif cancel:
            self.pending = None
