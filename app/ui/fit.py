"""Panel content that fits the content region's width (the panel has no horizontal scrollbar):
prose that wraps, rows of buttons that flow onto the next line, a text field beside its button,
and the width of the controls that leaves their labels room (tests/ui/test_panel_fit.py draws
every section and checks nothing passes the right edge)."""
from __future__ import annotations

from imgui_bundle import imgui


def shown(label: str) -> str:
    """The part of an ImGui label that is drawn (before '##')."""
    return label.split("##", 1)[0]


def button_width(label: str) -> float:
    return imgui.calc_text_size(shown(label)).x + 2 * imgui.get_style().frame_padding.x


class ButtonRow:
    """Buttons left to right: the next one goes on a new line when it would pass the content
    region's right edge. One row per ``ButtonRow()``."""

    def __init__(self, first: bool = True):
        self.first = first  # False: the row continues the line of an item drawn before it

    def place(self, width: float) -> None:
        """Put the cursor where the next item ``width`` wide goes."""
        if self.first:
            self.first = False
            return
        # Decided before same_line: a same_line then new_line left the cursor past the edge,
        # which counts in the window's content width.
        edge = imgui.get_cursor_screen_pos().x + imgui.get_content_region_avail().x
        if imgui.get_item_rect_max().x + imgui.get_style().item_spacing.x + width <= edge:
            imgui.same_line()  # the cursor past the last button and the item spacing

    def button(self, label: str) -> bool:
        self.place(button_width(label))
        return imgui.button(label)


def text_disabled_wrapped(text: str) -> None:
    """imgui.text_disabled, wrapped at the content region's right edge."""
    imgui.push_text_wrap_pos(0.0)
    imgui.text_disabled(text)
    imgui.pop_text_wrap_pos()


def input_with_button(label: str, text: str, button: str) -> tuple[str, bool]:
    """A text field, its label and a button on one line that fits: (text, clicked)."""
    style = imgui.get_style()
    rest = (imgui.calc_text_size(shown(label)).x + style.item_inner_spacing.x + style.item_spacing.x
            + button_width(button))
    imgui.set_next_item_width(max(imgui.get_content_region_avail().x - rest, 4 * imgui.get_font_size()))
    _, text = imgui.input_text(label, text)
    return text, ButtonRow(first=False).button(button)


def label_room(labels) -> float:
    """The item width (negative: from the right edge) that leaves the longest label room."""
    widest = max((imgui.calc_text_size(shown(lab)).x for lab in labels), default=0.0)
    return -(widest + imgui.get_style().item_inner_spacing.x)


TOOLTIP_WRAP_EM = 28.0  # a tooltip's lines wrap at this many font heights (or half the window)


def tooltip_wrap_px() -> float:
    return min(TOOLTIP_WRAP_EM * imgui.get_font_size(), 0.5 * imgui.get_io().display_size.x)


def item_tooltip(text: str) -> None:
    """imgui.set_item_tooltip, wrapped: a long doc line breaks instead of running past the window."""
    if imgui.begin_item_tooltip():
        imgui.push_text_wrap_pos(tooltip_wrap_px())
        imgui.text_unformatted(text)
        imgui.pop_text_wrap_pos()
        imgui.end_tooltip()


def ms_text(v) -> str:
    """A time in ms in at most 7 characters ('-' for none): 3 decimals below 10 ms, fewer above,
    so a table column of a slow frame (llvmpipe's 1,035 ms) is not clipped."""
    if v is None:
        return "-"
    a = abs(v)
    return f"{v:.3f}" if a < 10 else f"{v:.2f}" if a < 100 else f"{v:.1f}" if a < 1000 else f"{v:.0f}"
