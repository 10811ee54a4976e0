"""The panel's "Compare (A/B)" section: start B from A or a preset, the viewport mode, B's
settings (keys where B differs from A highlighted), both timing tables side by side, both
memories, and each side's error against the exact references (app/ui/compare_mode.py holds
the state; this module only draws it and answers with what the user asked for)."""
from __future__ import annotations

from dataclasses import dataclass

from imgui_bundle import imgui

from app.compare import FOLLOWS_A
from app.errors import PsmlabError
from app.ui.compare_mode import MODES, CompareMode
from app.ui.fit import ButtonRow, label_room, ms_text, text_disabled_wrapped
from app.ui.panels import HIGHLIGHT_COLOR, SettingsPanel, error_text

B_SIZE_NOTE = "B renders at A's size"  # app/compare.py Compare.render_b: B's own render.size is not used
B_CLOCK_NOTE = "B runs on A's clock (Space pauses both)"  # Compare.render_b: B takes A's render.animate


@dataclass
class CompareEvents:
    start: object = None  # Settings B starts from (A's or a preset's), or None
    stop: bool = False
    b_settings: object = None
    swap: bool = False
    keep: bool = False


class ComparePanel:
    def __init__(self, presets_panel):
        self.settings_panel = SettingsPanel()
        self.presets_panel = presets_panel  # B may start from one of its presets

    def draw(self, mode: CompareMode, a_settings, scene, buffer_size, keep_size: bool) -> CompareEvents:
        ev = CompareEvents()
        imgui.push_id("compare")
        if not mode.on:
            self._draw_start(ev, mode, a_settings, scene, keep_size)
            if mode.error:
                error_text(mode.error)
            imgui.pop_id()
            return ev
        row = ButtonRow()
        ev.stop = row.button("stop compare")
        ev.swap = row.button("swap A/B (X)")
        ev.keep = row.button("keep B (K)")
        self._draw_view(mode)
        if mode.error:
            error_text(mode.error)
        for line in mode.memory_lines():
            imgui.text_wrapped(line)
        self._draw_timings(mode)
        self._draw_errors(mode)
        changed = sorted(a_settings.diff(mode.cmp.b.settings) - set(FOLLOWS_A))
        imgui.text_wrapped(f"B differs from A in: {', '.join(changed) if changed else 'nothing'}")
        if imgui.tree_node("B's settings"):
            ev.b_settings = self.settings_panel.draw(mode.cmp.b.settings, scene, buffer_size, highlight=set(changed),
                                                     notes={"render.size": B_SIZE_NOTE, "render.animate": B_CLOCK_NOTE})
            imgui.tree_pop()
        imgui.pop_id()
        return ev

    def _draw_start(self, ev, mode, a_settings, scene, keep_size):
        row = ButtonRow()
        if row.button("compare: B from A"):
            ev.start = a_settings.copy()
        for path in self.presets_panel.presets():
            if row.button(f"B from {path.stem}"):
                try:
                    ev.start = self.presets_panel.load(path, a_settings, scene, keep_size)
                except PsmlabError as exc:  # a bad preset file: say so, stay out of compare mode
                    mode.error = str(exc)

    @staticmethod
    def _draw_view(mode: CompareMode):
        for i, m in enumerate(MODES):
            if i:
                imgui.same_line()
            if imgui.radio_button(m, mode.mode == m):
                mode.mode = m
        if mode.mode == "split":
            # The value is in the label, not in the slider's frame: a text centred there sits under the grab.
            imgui.set_next_item_width(label_room(["divider 0.00"]))
            _, mode.divider = imgui.slider_float(f"divider {mode.divider:.2f}###divider", mode.divider, 0.0, 1.0, "")
            text_disabled_wrapped("or drag the line between A (left) and B (right) in the image")
        elif mode.mode == "diff":
            imgui.set_next_item_width(label_room(["scale (8-bit)"]))
            _, mode.scale = imgui.slider_float("scale (8-bit)", mode.scale, 1.0, 128.0, "+-%.0f",
                                               imgui.SliderFlags_.logarithmic)
            _diverging_legend()
            text_disabled_wrapped(f"B - A, mean of RGB: blue -{mode.scale:.0f} (B darker), white 0, red +{mode.scale:.0f}")
        else:
            text_disabled_wrapped(f"showing {mode.image_view().upper()}")

    @staticmethod
    def _draw_timings(mode: CompareMode):
        flags = imgui.TableFlags_.borders | imgui.TableFlags_.row_bg | imgui.TableFlags_.sizing_stretch_prop
        if imgui.begin_table("compare_timings", 3, flags):
            for col, weight in (("pass (mean ms)", 2.0), ("A", 1.0), ("B", 1.0)):
                imgui.table_setup_column(col, imgui.TableColumnFlags_.width_stretch, weight)
            imgui.table_headers_row()
            for name, a, b in mode.timing_rows():
                imgui.table_next_row()
                for cell in (name, _ms(a), _ms(b)):
                    imgui.table_next_column()
                    imgui.text(cell)
            imgui.end_table()

    @staticmethod
    def _draw_errors(mode: CompareMode):
        if mode.progress is not None:
            done, total = mode.progress
            imgui.progress_bar(done / total, imgui.ImVec2(-1, 0), f"errors: step {done} of {total}")
        elif imgui.button("compute errors"):
            mode.ask_errors()
        if mode.progress is None:
            text_disabled_wrapped("the errors of the frame shown at the click, against the exact references "
                                  "(its time and camera held while they compute)")
        cached = mode.last_errors
        if cached is None:
            imgui.text_disabled("errors: not computed yet")
            return
        standing = mode.errors_standing()
        t = mode.errors_state.time
        if standing == "moved":
            text_disabled_wrapped(f"errors of the frame at t = {t:.2f} s (asked for then; the scene has animated on since)")
        elif standing == "stale":
            text_disabled_wrapped(f"errors below are for an earlier state (t = {t:.2f} s; settings or camera changed "
                                  f"since): compute again")
        else:
            text_disabled_wrapped(f"errors of this frame (t = {t:.2f} s)")
        if imgui.begin_table("compare_errors", 3, imgui.TableFlags_.borders | imgui.TableFlags_.sizing_stretch_prop):
            for col, weight in (("error", 3.0), ("A", 1.0), ("B", 1.0)):
                imgui.table_setup_column(col, imgui.TableColumnFlags_.width_stretch, weight)
            imgui.table_headers_row()
            for label, get in (("PSM RMSE, receivers", lambda e: (e.psm or {}).get("receivers_rmse")),
                               ("PSM RMSE, cloud", lambda e: (e.psm or {}).get("cloud_rmse")),
                               ("AO mean |err|", lambda e: e.ao_mean_abs)):
                imgui.table_next_row()
                imgui.table_next_column()
                imgui.text(label)
                values = [None if cached[s] is None else get(cached[s]) for s in ("a", "b")]
                for v, other in ((values[0], values[1]), (values[1], values[0])):
                    imgui.table_next_column()
                    better = v is not None and other is not None and v < other
                    (imgui.text_colored(HIGHLIGHT_COLOR, f"{v:.4f}") if better else imgui.text("-" if v is None else f"{v:.4f}"))
            imgui.end_table()


def _diverging_legend(height: float = 10.0):
    """The difference's colour scale (colormap.glsl's COLORMAP_DIVERGING): blue, white, red."""
    width = imgui.get_content_region_avail().x
    lo = imgui.get_cursor_screen_pos()
    u32 = imgui.color_convert_float4_to_u32
    blue, white, red = (u32(imgui.ImVec4(*rgb, 1.0)) for rgb in ((0.1, 0.3, 0.95), (1.0, 1.0, 1.0), (0.9, 0.1, 0.05)))
    draw = imgui.get_window_draw_list()
    mid = lo.x + width / 2
    draw.add_rect_filled_multi_color(lo, imgui.ImVec2(mid, lo.y + height), blue, white, white, blue)
    draw.add_rect_filled_multi_color(imgui.ImVec2(mid, lo.y), imgui.ImVec2(lo.x + width, lo.y + height), white, red, red, white)
    imgui.dummy(imgui.ImVec2(width, height))


def _ms(v) -> str:
    return ms_text(v)
