"""Drive the real Viewer as a user does, for the window tests of issue 35 (tests/ui/artist_session.py).

``Driver`` sends events through moderngl-window's own pyglet handlers (``on_mouse_motion``,
``on_mouse_press``, ``on_key_press``, ``on_mouse_scroll``: what pyglet calls for X's events;
its y axis points up, so UI coordinates are flipped here) and finds what to click where the
panel drew it: while a frame draws, the imgui item calls the panels make (buttons, headers,
sliders, texts, ...) are wrapped to note each item's label, text and rectangle, and the window
it sits in. Nothing of the viewer is called but ``frame`` (the loop's one step) and
``save_window`` (what the P key does).
"""
from __future__ import annotations

from dataclasses import dataclass

from imgui_bundle import imgui, implot

ITEMS = ("text", "text_disabled", "text_colored", "text_wrapped", "text_unformatted", "button", "radio_button",
         "checkbox", "slider_int", "slider_float", "combo", "collapsing_header", "tree_node", "progress_bar",
         "input_int", "drag_float2", "color_button", "image")
DT = 1.0 / 60.0


@dataclass
class Item:
    kind: str
    label: str  # the first string argument (a label, or a text's string)
    window: str  # the root window's name
    rect: tuple  # (x0, y0, x1, y1), UI coordinates
    args: tuple

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.rect[0] + self.rect[2]) / 2, (self.rect[1] + self.rect[3]) / 2)


class Driver:
    def __init__(self, monkeypatch_setattr, viewer, wnd):
        """``monkeypatch_setattr``: a setattr that is undone later (pytest's monkeypatch.setattr),
        or plain setattr in a process of its own."""
        self.viewer, self.wnd = viewer, wnd
        self.items: list[Item] = []  # the last frame's
        self.plots: list[tuple[str, tuple]] = []  # (title, rect) of each ImPlot plot drawn
        self.windows: dict[str, tuple] = {}  # window name -> (x, y, w, h), the last frame's
        self._drawing: list[Item] = []
        self._plots: list = []
        self._plot_rects: list = []
        self._titles: list[str] = []
        for name in ITEMS:
            monkeypatch_setattr(imgui, name, self._wrap(name, getattr(imgui, name)))
        monkeypatch_setattr(imgui, "begin", self._wrap_begin(imgui.begin))
        monkeypatch_setattr(implot, "begin_plot", self._wrap_begin_plot(implot.begin_plot))
        monkeypatch_setattr(implot, "end_plot", self._wrap_end_plot(implot.end_plot))
        self.pointer = (float(wnd.width) - 2, float(wnd.height) / 2)

    # -- noting what is drawn ---------------------------------------------------------------
    def _wrap(self, name, real):
        def call(*args, **kwargs):
            out = real(*args, **kwargs)
            w = imgui.internal.get_current_window()
            lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            label = next((a for a in args if isinstance(a, str)), "")
            self._drawing.append(Item(name, label, w.root_window.name if w is not None else "",
                                      (lo.x, lo.y, hi.x, hi.y), args))
            return out
        return call

    def _wrap_begin(self, real):
        def call(name, *args, **kwargs):
            out = real(name, *args, **kwargs)
            self._titles.append(name)
            return out
        return call

    def _wrap_begin_plot(self, real):
        def call(title, *args, **kwargs):
            self._plots.append(title)
            return real(title, *args, **kwargs)
        return call

    def _wrap_end_plot(self, real):
        def call(*args, **kwargs):
            out = real(*args, **kwargs)
            lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            self._plot_rects.append((self._plots[-1], (lo.x, lo.y, hi.x, hi.y)))
            return out
        return call

    # -- frames -----------------------------------------------------------------------------
    def frame(self, n: int = 1) -> None:
        for _ in range(n):
            self._drawing, self._titles, self._plots, self._plot_rects = [], [], [], []
            assert self.viewer.frame(DT)
            self.items, self.plots, self.titles = self._drawing, self._plot_rects, self._titles
            self.windows = {}
            for title in (*self.titles, "##Tooltip_00", "##Tooltip_01"):  # tooltips open without imgui.begin
                w = imgui.internal.find_window_by_name(title)
                if w is not None and w.active:
                    self.windows[title] = (w.pos.x, w.pos.y, w.size.x, w.size.y)
            err = self.wnd.ctx.error
            assert err == "GL_NO_ERROR", err

    def find(self, kind: str | tuple, starts: str, window: str | None = None) -> Item:
        kinds = (kind,) if isinstance(kind, str) else kind
        for it in self.items:
            if it.kind in kinds and it.label.startswith(starts) and (window is None or it.window == window):
                return it
        raise AssertionError(f"no {kinds} item starting {starts!r} drawn; drawn: "
                             f"{[(i.kind, i.label[:40]) for i in self.items][:200]}")

    def texts(self, window: str | None = None) -> list[str]:
        return [it.label for it in self.items if it.kind.startswith("text") and (window is None or it.window == window)]

    def after(self, starts: str, n: int, kinds=("text", "text_colored")) -> list[str]:
        """The ``n`` texts drawn after the text starting ``starts`` (a table row's cells)."""
        i = next(k for k, it in enumerate(self.items) if it.kind.startswith("text") and it.label.startswith(starts))
        return [it.label for it in self.items[i + 1:] if it.kind in kinds][:n]

    # -- events (UI coordinates, y down; pyglet's y is up) ------------------------------------
    def _y(self, y: float) -> int:
        return int(round(self.wnd.height - y))

    def move(self, x: float, y: float) -> None:
        px, py = self.pointer
        self.wnd.on_mouse_motion(int(round(x)), self._y(y), int(round(x - px)), int(round(py - y)))
        self.pointer = (x, y)

    def press(self, button=None) -> None:
        self.wnd.on_mouse_press(int(round(self.pointer[0])), self._y(self.pointer[1]), button or self._left(), 0)

    def release(self, button=None) -> None:
        self.wnd.on_mouse_release(int(round(self.pointer[0])), self._y(self.pointer[1]), button or self._left(), 0)

    def drag_to(self, x: float, y: float, button=None) -> None:
        px, py = self.pointer
        self.wnd.on_mouse_drag(int(round(x)), self._y(y), int(round(x - px)), int(round(py - y)), button or self._left(), 0)
        self.pointer = (x, y)

    def click(self, pos) -> None:
        """Move there, press, release: a frame after each, as a hand is slower than a frame."""
        self.move(*pos)
        self.frame()
        self.press()
        self.frame()
        self.release()
        self.frame()

    def reveal(self, kind, starts: str, window: str = "psmlab", tries: int = 40) -> Item:
        """The item, scrolled into its window's view with the wheel over that window (as a user
        would before clicking it)."""
        for _ in range(tries):
            it = self.find(kind, starts, window)
            x, y, w, h = self.windows[window]
            top = y + 2 * (imgui.get_frame_height())  # under the title bar
            if it.rect[1] >= top and it.rect[3] <= y + h - 4:
                return it
            self.move(x + w / 2, y + h / 2)
            self.scroll(-1 if it.rect[3] > y + h - 4 else 1)
            self.frame()
        raise AssertionError(f"{kind} {starts!r} did not scroll into view of {window}")

    def click_item(self, kind, starts: str, window: str = "psmlab") -> None:
        self.click(self.reveal(kind, starts, window).centre)

    def key(self, name: str) -> None:
        import pyglet

        code = getattr(pyglet.window.key, name)
        self.wnd.on_key_press(code, 0)
        self.wnd.on_key_release(code, 0)

    def scroll(self, notches: float) -> None:
        self.wnd.on_mouse_scroll(int(round(self.pointer[0])), self._y(self.pointer[1]), 0, notches)

    @staticmethod
    def _left():
        import pyglet

        return pyglet.window.mouse.LEFT
