"""What a Dear ImGui window draws past its content region's right edge, found while it draws.

``PanelBounds(monkeypatch, window="psmlab")`` wraps the imgui calls the panels make (text,
buttons, sliders, ...): after each one, the item's rect is held against the current work rect
(the window's content region; a table cell's inside a table); each table header's label
against its column's width; and at ``imgui.end`` the window's furthest cursor (what sets its
content width, so anything not wrapped here too) against its content region. With
``open_all`` every collapsing header and tree node is drawn open. Only the named window is
checked, and only while ``checking`` is on (the frames after its size and scrollbar settle).
"""
from __future__ import annotations

from imgui_bundle import imgui

ITEMS = ("text", "text_disabled", "text_colored", "text_wrapped", "bullet_text", "button", "small_button", "color_button", "bullet", "separator_text",
         "checkbox", "radio_button", "slider_int", "slider_float", "drag_float2", "combo", "input_text",
         "input_int", "input_int2", "progress_bar", "dummy", "image", "collapsing_header", "tree_node",
         "label_text", "selectable")
TOLERANCE_PX = 0.5


class PanelBounds:
    def __init__(self, monkeypatch, window: str = "psmlab", open_all: bool = True):
        self.window = window
        self.checking = False
        self.overflows: list[str] = []
        self._columns: list[str] = []
        for name in ITEMS:
            real = getattr(imgui, name)
            opener = name in ("collapsing_header", "tree_node") and open_all
            monkeypatch.setattr(imgui, name, self._item(name, real, opener))
        for name, wrap in (("end", self._end), ("table_setup_column", self._setup_column),
                           ("table_headers_row", self._headers_row), ("begin_table", self._begin_table)):
            monkeypatch.setattr(imgui, name, wrap(getattr(imgui, name)))

    def _in_window(self):
        if not self.checking:
            return None
        w = imgui.internal.get_current_window()
        return w if w is not None and w.root_window.name == self.window else None

    def _note(self, what: str, right: float, edge: float):
        if right > edge + TOLERANCE_PX:
            self.overflows.append(f"{what}: right edge {right:.1f} past {edge:.1f} by {right - edge:.1f} px")

    def _item(self, name, real, opener):
        def call(*args, **kwargs):
            if opener:
                imgui.set_next_item_open(True, imgui.Cond_.always)
            out = real(*args, **kwargs)
            w = self._in_window()
            if w is not None:
                label = str(args[0]) if args and isinstance(args[0], str) else ""
                # A collapsing header's frame reaches half the window padding past the content
                # region, by Dear ImGui's design (its label stays inside).
                edge = w.work_rect.max.x + (int(w.window_padding.x * 0.5) if name == "collapsing_header" else 0)
                self._note(f"{name}({label[:70]!r})", imgui.get_item_rect_max().x, edge)
            return out
        return call

    def _end(self, real):
        def end():
            w = self._in_window()
            if w is not None and w.name == self.window:
                self._note(f"window {self.window!r} content", w.dc.cursor_max_pos.x, w.work_rect.max.x)
            real()
        return end

    def _begin_table(self, real):
        def begin_table(*args, **kwargs):
            self._columns = []
            return real(*args, **kwargs)
        return begin_table

    def _setup_column(self, real):
        def setup(label, *args, **kwargs):
            self._columns.append(label)
            return real(label, *args, **kwargs)
        return setup

    def _headers_row(self, real):
        def headers_row():
            real()
            if self._in_window() is None:
                return
            for i, label in enumerate(self._columns):
                imgui.table_set_column_index(i)  # the cursor at the cell's left: avail = the column's width
                width = imgui.calc_text_size(label).x
                avail = imgui.get_content_region_avail().x
                if width > avail + TOLERANCE_PX:
                    self.overflows.append(f"table header {label!r}: {width:.1f} px in a {avail:.1f} px column")
        return headers_row
