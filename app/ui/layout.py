"""Where things go in the window: the panel (left, its width), the area left to the image, the
debug-view window (picture-in-picture at the top right, or an info box over a full-window view).

The geometry (``panel_width_px``, ``free_area``, ``fit_viewport``, ``ui_rect``) is plain
arithmetic and testable without a window. ``PanelLayout`` owns the panels of app/ui/panels.py
and draws them with Dear ImGui; it only reads what it is handed and answers with a
``PanelEvents`` of what the user asked for (new settings, a scene, a screenshot, a camera reset,
a pick on the picture-in-picture image), which the viewer carries out.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from imgui_bundle import imgui

from app.ui.camera_input import KEYS
from app.ui.compare_panel import ComparePanel
from app.ui.fit import text_disabled_wrapped
from app.ui.ray_plot import RayPlotPanel
from app.ui.panels import DebugViewPanel, ScenePanel, SettingsPanel, TimingsPanel, draw_errors, draw_help
from app.ui.presets_panel import PresetsPanel

PANEL_WIDTH_PX = 420
PANEL_MARGIN_PX = 6
PANEL_MIN_WIDTH_PX = 280
PANEL_MAX_SHARE = 0.45  # of the window's width: a small window keeps over half for the image
FREE_AREA_MIN_SHARE = 0.3  # a full-window view narrower than this beside the panel goes under it
PIP_SHARE = 0.34  # picture-in-picture width, of the window's
WINDOW_INSET_PX = 8  # the debug-view window's distance from the window's corner


def panel_width_px(window_width: int) -> int:
    """The panel's first width: at most PANEL_WIDTH_PX, leaving over half of a small window to the image."""
    return int(min(PANEL_WIDTH_PX, max(window_width * PANEL_MAX_SHARE, PANEL_MIN_WIDTH_PX)))


def free_area(buffer_size, panel_right_px: float, show_panel: bool) -> tuple[int, int, int, int]:
    """(x, y, w, h) in framebuffer pixels right of the panel, where a full-window view is not hidden;
    the whole window when the panel is hidden or leaves too little."""
    bw, bh = buffer_size
    x = int(panel_right_px) if show_panel else 0
    return (x, 0, bw - x, bh) if bw - x >= bw * FREE_AREA_MIN_SHARE else (0, 0, bw, bh)


def fit_viewport(image_size, area) -> tuple[int, int, int, int]:
    """The GL viewport that shows an image of ``image_size`` as large as fits in ``area``
    (x, y, w, h), centred, aspect kept (1:1 when render.size follows the window)."""
    ax, ay, aw, ah = area
    iw, ih = image_size
    scale = min(aw / iw, ah / ih)
    w, h = max(1, int(iw * scale)), max(1, int(ih * scale))
    return (ax + (aw - w) // 2, ay + (ah - h) // 2, w, h)


def ui_rect(viewport, window_size, buffer_size) -> tuple[float, float, float, float]:
    """A GL viewport (framebuffer pixels, origin bottom-left) in UI coordinates (origin top-left)."""
    x, y, w, h = viewport
    bw, bh = buffer_size
    sx, sy = window_size[0] / max(bw, 1), window_size[1] / max(bh, 1)
    return (x * sx, (bh - y - h) * sy, w * sx, h * sy)


@dataclass
class PanelInputs:
    """What the panel shows this frame."""

    scene: object
    scene_time_s: float
    settings: object
    errors: list
    messages: list
    timings: list
    window_size: tuple
    buffer_size: tuple
    compare: object = None  # the viewer's CompareMode (app/ui/compare_mode.py)
    stats: dict | None = None  # the last frame's Frame.stats (psm.memory_bytes, ...)


@dataclass
class PanelEvents:
    """What the user asked for this frame; None / False where nothing."""

    settings: object = None
    scene: object = None
    screenshot: bool = False
    reset_camera: bool = False
    pick: tuple | None = None  # (position, image rect), UI coordinates, of a click on the PiP image
    compare: object = None  # CompareEvents of the compare section, when drawn


class PanelLayout:
    def __init__(self, views: dict, debug_view: str | None = None, preset: str | None = None):
        self.settings_panel = SettingsPanel()
        self.timings_panel = TimingsPanel()
        self.presets_panel = PresetsPanel(current=preset)
        self.scene_panel = ScenePanel()
        self.views_panel = DebugViewPanel(views, debug_view)
        self.compare_panel = ComparePanel(self.presets_panel)
        self.ray_panel = RayPlotPanel()  # the viewer updates it while its section is open
        self.show_panel = True
        self.panel_right_px = 0.0  # right edge of the panel, last frame, framebuffer pixels

    def toggle_panel(self) -> None:
        self.show_panel = not self.show_panel

    def free_area(self, buffer_size):
        return free_area(buffer_size, self.panel_right_px, self.show_panel)

    def draw(self, ui, inputs: PanelInputs, view, view_image, shown_rect) -> PanelEvents:
        """The panel (when shown) and the debug-view window, between imgui.new_frame and render."""
        events = PanelEvents()
        self.ray_panel.open = False  # until its section is drawn open
        if self.show_panel:
            self._draw_panel(ui, inputs, events)
        if view is not None:
            self._draw_view_window(ui, inputs.window_size, view, view_image, shown_rect, events)
        return events

    def _draw_panel(self, ui, inputs: PanelInputs, events: PanelEvents) -> None:
        w, h = inputs.window_size
        imgui.set_next_window_pos(imgui.ImVec2(PANEL_MARGIN_PX, PANEL_MARGIN_PX), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size(imgui.ImVec2(panel_width_px(w), h - 2 * PANEL_MARGIN_PX), imgui.Cond_.first_use_ever)
        imgui.begin("psmlab")
        scale_x = inputs.buffer_size[0] / max(w, 1)
        self.panel_right_px = (imgui.get_window_pos().x + imgui.get_window_size().x) * scale_x
        size = inputs.settings["render.size"]
        imgui.text_wrapped(f"{Path(inputs.scene.path).name}  |  render {size[0]}x{size[1]}  |  t = {inputs.scene_time_s:.2f} s")
        events.screenshot = imgui.button("screenshot (P)")
        imgui.same_line()
        events.reset_camera = imgui.button("reset camera (R)")
        draw_errors(inputs.errors)
        for m in inputs.messages:
            text_disabled_wrapped(m)
        self._draw_sections(ui, inputs, events)
        if imgui.collapsing_header("Help (keys)"):
            draw_help(KEYS)
        imgui.end()

    def _draw_sections(self, ui, inputs: PanelInputs, events: PanelEvents) -> None:
        """Each section edits the settings the one before it left (two edits in a frame both count)."""
        settings = inputs.settings
        if imgui.collapsing_header("Settings", imgui.TreeNodeFlags_.default_open):
            self.settings_panel.stats = inputs.stats or {}
            settings = _newer(settings, self.settings_panel.draw(settings, inputs.scene, inputs.buffer_size), events)
        if inputs.compare is not None:
            open_flags = imgui.TreeNodeFlags_.default_open if inputs.compare.on else 0
            if imgui.collapsing_header("Compare (A/B)", open_flags):
                events.compare = self.compare_panel.draw(inputs.compare, settings, inputs.scene, inputs.buffer_size,
                                                         keep_size=self.settings_panel.size_picker.follow_window)
        if imgui.collapsing_header("GPU timings", imgui.TreeNodeFlags_.default_open):
            self.timings_panel.draw(inputs.timings)
        if imgui.collapsing_header("Scene"):
            events.scene = self.scene_panel.draw(inputs.scene)
        if imgui.collapsing_header("Presets"):
            new = self.presets_panel.draw(settings, inputs.scene, keep_size=self.settings_panel.size_picker.follow_window)
            settings = _newer(settings, new, events)
        ray_flags = imgui.TreeNodeFlags_.default_open if self.ray_panel.start_open else 0
        self.ray_panel.open = imgui.collapsing_header("Ray plot (T along a light ray)", ray_flags)
        if self.ray_panel.open:
            self.ray_panel.draw(imgui.get_content_region_avail().x)
        views_open = imgui.TreeNodeFlags_.default_open if self.views_panel.active else 0
        if imgui.collapsing_header("Debug view", views_open):
            _newer(settings, self.views_panel.draw(ui, settings), events)

    def _draw_view_window(self, ui, window_size, view, view_image, shown_rect, events: PanelEvents) -> None:
        w, h = window_size
        title = f"debug view: {view.spec.name}"
        overlay = view.overlay
        if view_image is None:
            # Say so where the view would be, not only in the panel.
            imgui.set_next_window_pos(imgui.ImVec2(w * 0.5, h * 0.5), imgui.Cond_.always, imgui.ImVec2(0.0, 0.5))
            imgui.set_next_window_size(imgui.ImVec2(min(w * 0.45, 480), 0), imgui.Cond_.always)
            imgui.begin(title, None, imgui.WindowFlags_.no_collapse)
            imgui.text_wrapped(view.status)
            imgui.end()
        elif self.views_panel.full_window:
            if overlay is not None:
                # Under every ImGui window, over the image blitted right of the panel.
                overlay.draw(imgui.get_background_draw_list(), shown_rect)
                imgui.set_next_window_pos(imgui.ImVec2(w - WINDOW_INSET_PX, h - WINDOW_INSET_PX),
                                          imgui.Cond_.first_use_ever, imgui.ImVec2(1.0, 1.0))
                imgui.set_next_window_bg_alpha(0.8)
                imgui.begin(title, None, imgui.WindowFlags_.always_auto_resize)
                overlay.draw_info()
                imgui.end()
        else:
            imgui.set_next_window_pos(imgui.ImVec2(w - WINDOW_INSET_PX, WINDOW_INSET_PX), imgui.Cond_.first_use_ever,
                                      imgui.ImVec2(1.0, 0.0))
            imgui.begin(title, None, imgui.WindowFlags_.always_auto_resize)
            events.pick = _picture_in_picture(ui, view, view_image, w * PIP_SHARE)
            imgui.end()


def _newer(settings, new, events: PanelEvents):
    """``new`` when a section changed the settings (and noted in ``events``), else ``settings``."""
    if new is None:
        return settings
    events.settings = new
    return new


def _picture_in_picture(ui, view, view_image, width: float):
    """The view's image ``width`` wide, its overlay over it; (click position, image rect) on a click."""
    iw, ih = view_image.size
    shown = (width, width * ih / iw)
    ui.image(view_image, shown)
    if view.overlay is None:
        return None
    lo = imgui.get_item_rect_min()
    rect = (lo.x, lo.y, shown[0], shown[1])
    view.overlay.draw(imgui.get_window_draw_list(), rect)
    pick = None
    if imgui.is_item_clicked():
        pos = imgui.get_mouse_pos()
        pick = ((pos.x, pos.y), rect)
    view.overlay.draw_info()
    return pick
