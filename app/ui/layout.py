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

PANEL_WIDTH_PX = 400  # the panel's first width at most; drag its right edge to resize it
PANEL_MARGIN_PX = 6
PANEL_MIN_WIDTH_PX = 320
PANEL_SHARE = 0.3  # of the window's width, first: 384 px of 1280, 320 of 960 (the image keeps the rest)
FREE_AREA_MIN_SHARE = 0.3  # a full-window view narrower than this beside the panel goes under it
PIP_SHARE = 0.34  # picture-in-picture width, of the window's
COMPARE_PIP_SHARE = 0.4  # in compare mode at most this share of the viewport's width
WINDOW_INSET_PX = 8  # the debug-view window's distance from the window's corner


def panel_width_px(window_width: int) -> int:
    """The panel's first width: PANEL_SHARE of the window, inside [PANEL_MIN_WIDTH_PX, PANEL_WIDTH_PX]."""
    return int(min(PANEL_WIDTH_PX, max(window_width * PANEL_SHARE, PANEL_MIN_WIDTH_PX)))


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
        self.panel_right_px = None  # right edge of the panel, last frame, framebuffer pixels (None: not drawn yet)
        self.panel_collapsed = False  # folded to its title bar (its arrow, or a double-click on it)
        self.ui_rects: list[tuple[float, float, float, float]] = []  # the windows drawn last frame, UI coordinates

    def toggle_panel(self) -> None:
        self.show_panel = not self.show_panel

    def free_area(self, buffer_size, window_size=None):
        """The viewport: the window right of the panel (framebuffer pixels); before the panel's
        first frame, right of where it will open."""
        right = self.panel_right_px
        if right is None:
            ww = (window_size or buffer_size)[0]
            right = (PANEL_MARGIN_PX + panel_width_px(ww)) * buffer_size[0] / max(ww, 1)
        return free_area(buffer_size, right, self.show_panel and not self.panel_collapsed)

    def over_ui(self, pos) -> bool:
        """``pos`` (UI coordinates) is over a window drawn last frame (the panel, a view's)."""
        x, y = pos[0], pos[1]
        return any(rx <= x <= rx + rw and ry <= y <= ry + rh for rx, ry, rw, rh in self.ui_rects)

    def draw(self, ui, inputs: PanelInputs, view, view_image, shown_rect) -> PanelEvents:
        """The panel (when shown) and the debug-view window, between imgui.new_frame and render."""
        events = PanelEvents()
        self.ray_panel.open = False  # until its section is drawn open
        self.ui_rects = []
        compare = inputs.compare if inputs.compare is not None and inputs.compare.on else None
        if compare is not None:
            draw_compare_labels(imgui.get_background_draw_list(), compare, shown_rect)
        if self.show_panel:
            self._draw_panel(ui, inputs, events)
        if view is not None:
            self._draw_view_window(ui, inputs.window_size, view, view_image, shown_rect, events,
                                   compare_on=compare is not None)
        return events

    def _note_window(self) -> None:
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        self.ui_rects.append((pos.x, pos.y, size.x, size.y))

    def _draw_panel(self, ui, inputs: PanelInputs, events: PanelEvents) -> None:
        w, h = inputs.window_size
        imgui.set_next_window_pos(imgui.ImVec2(PANEL_MARGIN_PX, PANEL_MARGIN_PX), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size(imgui.ImVec2(panel_width_px(w), h - 2 * PANEL_MARGIN_PX), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size_constraints(imgui.ImVec2(PANEL_MIN_WIDTH_PX * 0.75, 0), imgui.ImVec2(w * 0.9, h))
        expanded, _ = imgui.begin("psmlab")
        self._note_window()
        self.panel_collapsed = not expanded
        scale_x = inputs.buffer_size[0] / max(w, 1)
        self.panel_right_px = (imgui.get_window_pos().x + imgui.get_window_size().x) * scale_x
        if not expanded:
            imgui.end()
            return
        size = inputs.settings["render.size"]
        imgui.text_wrapped(f"{Path(inputs.scene.path).name}  |  render {size[0]}x{size[1]}  |  t = {inputs.scene_time_s:.2f} s")
        events.screenshot = imgui.button("screenshot (P)")
        imgui.same_line()
        events.reset_camera = imgui.button("reset camera (R)")
        draw_errors(inputs.errors)
        for m in inputs.messages:
            text_disabled_wrapped(m)
        self._draw_sections(ui, inputs, events)
        if _header("Help (keys)"):
            draw_help(KEYS)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        imgui.end()

    def _draw_sections(self, ui, inputs: PanelInputs, events: PanelEvents) -> None:
        """Each section edits the settings the one before it left (two edits in a frame both count).
        A section's content is indented under its header."""
        settings = inputs.settings
        if _header("Settings", imgui.TreeNodeFlags_.default_open):
            self.settings_panel.stats = inputs.stats or {}
            settings = _newer(settings, self.settings_panel.draw(settings, inputs.scene, inputs.buffer_size), events)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        if inputs.compare is not None:
            open_flags = imgui.TreeNodeFlags_.default_open if inputs.compare.on else 0
            if _header("Compare (A/B)", open_flags):
                events.compare = self.compare_panel.draw(inputs.compare, settings, inputs.scene, inputs.buffer_size,
                                                         keep_size=self.settings_panel.size_picker.follow_window)
                imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        if _header("GPU timings", imgui.TreeNodeFlags_.default_open):
            self.timings_panel.draw(inputs.timings)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        if _header("Scene"):
            events.scene = self.scene_panel.draw(inputs.scene)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        if _header("Presets"):
            new = self.presets_panel.draw(settings, inputs.scene, keep_size=self.settings_panel.size_picker.follow_window)
            settings = _newer(settings, new, events)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        ray_flags = imgui.TreeNodeFlags_.default_open if self.ray_panel.start_open else 0
        self.ray_panel.open = _header("Ray plot (T along a light ray)", ray_flags)
        if self.ray_panel.open:
            self.ray_panel.draw(imgui.get_content_region_avail().x)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())
        views_open = imgui.TreeNodeFlags_.default_open if self.views_panel.active else 0
        if _header("Debug view", views_open):
            _newer(settings, self.views_panel.draw(ui, settings), events)
            imgui.unindent(SECTION_INDENT_EM * imgui.get_font_size())

    def _draw_view_window(self, ui, window_size, view, view_image, shown_rect, events: PanelEvents,
                          compare_on: bool = False) -> None:
        w, h = window_size
        title = f"debug view: {view.spec.name}"
        overlay = view.overlay
        if compare_on and view_image is not None:
            # Compare mode has the viewport: the view is A's, beside it, and says so.
            imgui.set_next_window_pos(imgui.ImVec2(w - WINDOW_INSET_PX, WINDOW_INSET_PX), imgui.Cond_.always,
                                      imgui.ImVec2(1.0, 0.0))
            imgui.begin(f"{title} (A)###{title}", None, imgui.WindowFlags_.always_auto_resize)
            self._note_window()
            width = min(w * PIP_SHARE, shown_rect[2] * COMPARE_PIP_SHARE)  # the split stays in sight
            imgui.push_text_wrap_pos(imgui.get_cursor_pos_x() + width)
            imgui.text_disabled(COMPARE_VIEW_NOTE)
            imgui.pop_text_wrap_pos()
            events.pick = _picture_in_picture(ui, view, view_image, width)
            imgui.end()
            return
        if view_image is None:
            # Say so where the view would be, not only in the panel.
            imgui.set_next_window_pos(imgui.ImVec2(w * 0.5, h * 0.5), imgui.Cond_.always, imgui.ImVec2(0.0, 0.5))
            imgui.set_next_window_size(imgui.ImVec2(min(w * 0.45, 480), 0), imgui.Cond_.always)
            imgui.begin(title, None, imgui.WindowFlags_.no_collapse)
            self._note_window()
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
                self._note_window()
                overlay.draw_info()
                imgui.end()
        else:
            imgui.set_next_window_pos(imgui.ImVec2(w - WINDOW_INSET_PX, WINDOW_INSET_PX), imgui.Cond_.first_use_ever,
                                      imgui.ImVec2(1.0, 0.0))
            imgui.begin(title, None, imgui.WindowFlags_.always_auto_resize)
            self._note_window()
            events.pick = _picture_in_picture(ui, view, view_image, w * PIP_SHARE)
            imgui.end()


SECTION_INDENT_EM = 0.75  # a section's content under its header (ImGui's tree indent is 21 px: too much room lost)
COMPARE_VIEW_NOTE = "compare mode has the viewport (A | B); this view is side A's"
LABEL_PAD_PX = 4


def _header(label: str, flags: int = 0) -> bool:
    """A collapsing header; when open, the content after it is indented (the caller unindents)."""
    opened = imgui.collapsing_header(label, flags)
    if opened:
        imgui.indent(SECTION_INDENT_EM * imgui.get_font_size())
    return opened


def compare_labels(view: str, divider: float, rect) -> list[tuple[str, float, float, str]]:
    """[(text, x, y, anchor)] naming the sides over compare mode's image at ``rect`` (UI
    coordinates): 'A' at the split's bottom left, 'B' at its bottom right (clear of a debug
    view's picture-in-picture at the top right), 'B - A' over the difference, 'A' or 'B' over
    flicker's side. ``anchor``: 'left' or 'right' (x is that edge); y is the box's top."""
    rx, ry, rw, rh = rect
    top = ry + rh - LABEL_PAD_PX - (imgui.get_font_size() + 2 * LABEL_PAD_PX)
    if view == "split":
        line = rx + divider * rw
        out = []
        if line - rx > 3 * LABEL_PAD_PX:
            out.append(("A", rx + LABEL_PAD_PX, top, "left"))
        if rx + rw - line > 3 * LABEL_PAD_PX:
            out.append(("B", rx + rw - LABEL_PAD_PX, top, "right"))
        return out
    return [({"diff": "B - A", "a": "A", "b": "B"}[view], rx + LABEL_PAD_PX, top, "left")]


def draw_compare_labels(draw, compare, rect) -> None:
    """White text on a black box for each of ``compare_labels`` (under every ImGui window)."""
    for text, x, y, anchor in compare_labels(compare.image_view(), compare.divider, rect):
        size = imgui.calc_text_size(text)
        x0 = x if anchor == "left" else x - size.x - 2 * LABEL_PAD_PX
        lo, hi = imgui.ImVec2(x0, y), imgui.ImVec2(x0 + size.x + 2 * LABEL_PAD_PX, y + size.y + 2 * LABEL_PAD_PX)
        draw.add_rect_filled(lo, hi, imgui.color_convert_float4_to_u32(imgui.ImVec4(0, 0, 0, 1)))
        draw.add_text(imgui.ImVec2(x0 + LABEL_PAD_PX, y + LABEL_PAD_PX),
                      imgui.color_convert_float4_to_u32(imgui.ImVec4(1, 1, 1, 1)), text)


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
