"""The window's panels: settings (generated from the schema), GPU timings, scenes, debug views
(presets: app/ui/presets_panel.py).

Panels only edit settings and read results (the house's one-way data flow): each ``draw``
returns the new Settings when the user changed something, and the window hands that copy to
the renderer. An edit goes through ``Setting.parse``, so it is always a valid value; a
refused preset file leaves the current settings as they are and its message is shown.
"""
from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
from imgui_bundle import imgui, implot

from app import SCENE_DIR
from app.errors import PsmlabError
from app.scene import Scene, load_scene
from app.profile import PATH_KEY_BY_NAME, PATH_KEYS, value_text
from app.shadows.technique import technique_class
from app.settings import GROUPS, SCHEMA, SCHEMA_BY_KEY, Settings
from app.ui.debug_views import COLORMAPS, LAYOUT_PSM_SLICE, VALUE_VECTOR
from app.ui.fit import ButtonRow, input_with_button, item_tooltip, label_room, ms_text, shown, text_disabled_wrapped
from app.ui.widgets import Nullable, SizePicker, widget_for

GROUP_TITLES = {"render": "Render", "particles": "Scene / Particles", "light": "Light", "psm": "PSM", "ssao": "SSAO"}
# Groups drawn inside another's header: the particle-shadow techniques' own settings sit under
# PSM (psm.mode picks the technique), labelled with their whole key.
PANEL_GROUP = {"fom": "psm", "moments": "psm"}
# Controls named for what they do, with their unit, where the key's last part alone would not say
# it (three keys end in "resolution"); the tooltip names the key. Other keys: their last part.
CONTROL_NAMES = {
    "render.shadow_map_size": "shadow map (texels per side)", "render.exposure": "exposure (linear)",
    "particles.radius": "radius (world units)", "particles.alpha": "peak opacity",
    "psm.resolution": "PSM size (texels per side)", "psm.depth": "PSM slices along the light",
    "psm.coverage": "coverage mask (skip empty rays)", "psm.coverage_tiles": "coverage tiles per side",
    "psm.format": "PSM storage", "psm.fetch": "self-shadow fetched per", "psm.fetch_grid": "fetch grid (cells per side)",
    "psm.memory_budget_mb": "memory budget (MiB)", "psm.keep_local": "keep voxelized copy (debug view)",
    "psm.mode": "particle shadows", "fom.resolution": "FOM map (texels per side)", "fom.coefficients": "Fourier terms K",
    "fom.window": "window (against ringing)", "moments.resolution": "moment map (texels per side)",
    "moments.count": "moments per texel", "ssao.radius_px": "AO radius (px)", "ssao.samples": "samples per pixel",
    "ssao.interleave": "interleave (1 = full-res)", "light.intensity": "sun intensity", "light.ambient": "sky intensity",
}
# The particle-shadow settings every technique answers to; the others show under the technique
# psm.mode picks (its settings_keys, app/shadows/*/technique.py), the path keys in their own section.
SHARED_SHADOW_KEYS = ("psm.mode", "psm.fetch", "psm.fetch_grid", "psm.memory_budget_mb")


def control_name(key: str) -> str:
    return CONTROL_NAMES.get(key, key.split(".", 1)[1])


def technique_shows(key: str, settings) -> bool:
    """Whether a particle-shadow key (psm.*, fom.*, moments.*) applies under settings' psm.mode."""
    if key in SHARED_SHADOW_KEYS:
        return True
    mode = settings["psm.mode"]
    return mode != "off" and key in technique_class(mode).settings_keys


# What the settings' controls are labelled with (the widgets' own sub-labels too): the controls
# leave the longest of them room at the panel's right edge.
LABELS = (*(control_name(s.key) for s in SCHEMA), "azimuth (deg)", "elevation (deg)", "W x H")

ERROR_COLOR = imgui.ImVec4(1.0, 0.45, 0.4, 1.0)
WARNING_COLOR = imgui.ImVec4(1.0, 0.8, 0.3, 1.0)
OK_COLOR = imgui.ImVec4(0.55, 0.9, 0.55, 1.0)
HIGHLIGHT_COLOR = imgui.ImVec4(1.0, 0.8, 0.25, 1.0)  # compare mode: a key where B differs from A


def scene_value(scene: Scene, key: str):
    """What a nullable key means when unset: the scene's own value (first emitter's, for
    per-emitter values; the total for the count)."""
    if key == "light.direction":
        return tuple(float(c) for c in scene.light.direction)
    emitters = scene.emitters
    if not emitters:
        return None
    if key == "particles.count":
        return int(sum(e.count for e in emitters))
    attr = key.split(".", 1)[1]
    return getattr(emitters[0], attr)


class SettingsPanel:
    """A control for every key of the schema, grouped by Setting.group."""

    def __init__(self):
        self.widgets = {s.key: widget_for(s) for s in SCHEMA}
        self.drawn_keys: set[str] = set()  # keys drawn by the last draw() (the tests check all are)
        self.error: str | None = None
        self.stats: dict = {}  # the last frame's Frame.stats, set by the layout
        self._changed_to: Settings | None = None  # draw()'s new settings so far
        # what auto chose on this GPU, set by the window each frame: ({key: (value, origin)}, Resolution)
        self.auto_info: tuple[dict, object] | None = None
        self.notice_dismissed = False  # the once-only "psmlab calibrate would measure this GPU"

    @property
    def size_picker(self) -> SizePicker:
        return self.widgets["render.size"]

    def apply(self, settings: Settings, key: str, raw) -> Settings:
        """A copy of ``settings`` with the widget's value for ``key``; SettingsError if refused."""
        s = self.widgets[key].s
        value = s.parse(self.widgets[key].write(raw), "UI")
        out = settings.copy()
        out.set(key, value, "UI")
        return out

    def draw(self, settings: Settings, scene: Scene, window_size=(1280, 720), open_all: bool = False,
             highlight: set | frozenset = frozenset(), notes: dict | None = None) -> Settings | None:
        """``highlight``: keys drawn in the highlight colour (compare mode: where B differs from A).
        ``notes``: {key: why}, keys shown as that note instead of a control (compare B's size)."""
        self._changed_to = None
        self.drawn_keys = set()
        imgui.push_item_width(label_room(LABELS))  # every control leaves the longest label room
        for group in (g for g in GROUPS if g not in PANEL_GROUP):
            if open_all:
                imgui.set_next_item_open(True)
            if not imgui.collapsing_header(GROUP_TITLES.get(group, group)):
                continue
            subgroup = group
            # The header's own keys first, then each technique's (fom.*, moments.*) in schema order.
            keys = [s for s in SCHEMA if PANEL_GROUP.get(s.group, s.group) == group and s.key not in PATH_KEY_BY_NAME]
            if group == "psm":  # only the technique psm.mode picks (and what every technique shares)
                current = self._changed_to or settings
                keys = [s for s in keys if technique_shows(s.key, current)]
            for s in sorted(keys, key=lambda s: s.group != group):
                if s.group != subgroup:  # fom.*, moments.*: under a heading, labelled without the prefix
                    subgroup = s.group
                    imgui.separator_text(s.group)
                self._draw_key(s, settings, scene, window_size, s.key in highlight, (notes or {}).get(s.key))
            if group == "psm" and "psm.memory_bytes" in self.stats:  # every allocation of the technique, bins included
                text_disabled_wrapped(f"{settings['psm.mode']} GPU memory: {self.stats['psm.memory_bytes'] / (1 << 20):.2f} MiB")
        self._draw_paths(settings, scene, window_size, open_all, highlight, notes)
        imgui.pop_item_width()
        if "psm.precision_loss" in self.stats:  # the talk's RGBA8 blending drops faint particles (issue 36)
            warning_text(self.stats["psm.precision_loss"])
        if self.error:
            error_text(self.error)
        return self._changed_to

    def _draw_paths(self, settings, scene, window_size, open_all, highlight, notes):
        """The path keys (app/profile.py): how each result is computed, not what it is. Collapsed
        by default; each shows what auto chose on this GPU and the times that decided it."""
        choices, res = self.auto_info if self.auto_info is not None else ({}, None)
        if res is not None and not res.measured_here and not self.notice_dismissed:
            text_disabled_wrapped(res.describe())
            if imgui.small_button("ok##auto_notice"):
                self.notice_dismissed = True
        if open_all:
            imgui.set_next_item_open(True)
        if not imgui.collapsing_header("How it is computed (auto paths)"):
            return
        if res is not None:
            text_disabled_wrapped(res.describe())
        profile = res.profile if res is not None else None
        for pk in PATH_KEYS:
            s = SCHEMA_BY_KEY[pk.key]
            self._draw_key(s, settings, scene, window_size, s.key in highlight, (notes or {}).get(s.key))
            if pk.key in choices:
                value, origin = choices[pk.key]
                text_disabled_wrapped(f"  auto -> {value_text(value)} ({origin}){_ms_text(profile, pk, settings)}")

    def _draw_key(self, s, settings: Settings, scene: Scene, window_size, highlight: bool, note: str | None):
        widget = self.widgets[s.key]
        label = control_name(s.key) + f"##{s.key}"
        if note is not None:
            text_disabled_wrapped(f"{shown(label)}: {note}")
            if imgui.is_item_hovered():
                item_tooltip(f"{s.key}: {s.doc}")
            return
        current = (self._changed_to or settings)[s.key]
        if highlight:
            imgui.push_style_color(imgui.Col_.text, HIGHLIGHT_COLOR)
        if isinstance(widget, SizePicker):
            changed, raw = widget.draw(label, current, window_size)
        elif isinstance(widget, Nullable):
            changed, raw = widget.draw(label, current, scene_value(scene, s.key))
        else:
            changed, raw = widget.draw(label, current)
        if highlight:
            imgui.pop_style_color()
        if imgui.is_item_hovered():
            item_tooltip(f"{s.key}: {s.doc}\nallowed: {s.allowed()}")
        self.drawn_keys.add(s.key)
        if changed:
            try:
                self._changed_to = self.apply(self._changed_to or settings, s.key, raw)
                self.error = None
            except PsmlabError as exc:
                self.error = str(exc)


def _ms_text(profile, pk, settings) -> str:
    """'; measured: compute 0.493, fragment 2.236 ms' from the profile's times for ``pk``."""
    c = profile.choices.get(pk.key) if profile is not None else None
    if c is None or not c.ms:
        return ""
    ms = c.ms
    if pk.per is not None:
        ms = ms.get(str(settings[pk.per]), {})
    if not isinstance(ms, dict) or not ms:
        return ""
    return "; measured: " + ", ".join(f"{k} {v:.3f}" for k, v in ms.items() if isinstance(v, (int, float))) + " ms"


class TimingsPanel:
    """Per-pass GPU table (last, mean, min, max over ``window`` frames) and a rolling stacked graph.
    ``serialize`` (a checkbox): each pass timed alone, the GPU idle before each scope
    (app/gpu/timers.py), instead of where the running frame's timestamps fall; the frame then runs
    slower, so the mode says so beside the table."""

    def __init__(self, history: int = 240, window: int = 60):
        self.window = window
        self.history: deque = deque(maxlen=history)  # per frame: {pass: last gpu ms}
        self.cpu_ms: deque = deque(maxlen=history)
        self.order: list[str] = []
        self.serialize = False
        self.frame: tuple[dict, float | None] | None = None  # (the frame's own GPU time summary, untimed ms)
        self.legend_drawn: list[str] = []  # the stacked graph's legend entries, last drawn

    def forget(self) -> None:
        """Drop the graph's history (compare's swap: it was the other side's)."""
        self.history.clear()
        self.cpu_ms.clear()

    def apply_mode(self, timers) -> bool:
        """Put ``timers`` (a GpuTimers) in this panel's mode; on a change, forget the numbers of
        the other mode (theirs and the graph's), so the two never mix. True if it changed."""
        if timers.serialize == self.serialize:
            return False
        timers.serialize = self.serialize
        timers.forget()
        self.history.clear()
        self.cpu_ms.clear()
        return True

    def record(self, rows: list[dict], cpu_ms: float | None, frame=None):
        self.frame = frame
        self.history.append({r["pass"]: r["last"] for r in rows if r["last"] is not None})
        for r in rows:
            if r["pass"] not in self.order:
                self.order.append(r["pass"])
        if cpu_ms is not None:
            self.cpu_ms.append(cpu_ms)

    def draw(self, rows: list[dict]):
        _, self.serialize = imgui.checkbox("time each pass alone", self.serialize)
        if imgui.is_item_hovered():
            item_tooltip("the GPU idle before each pass, so a pass's time is its own and not queued work's")
        total = {k: sum(r[k] for r in rows if r[k] is not None) for k in ("last", "mean")}
        flags = imgui.TableFlags_.borders | imgui.TableFlags_.row_bg | imgui.TableFlags_.sizing_stretch_prop
        if imgui.begin_table("gpu_timings", 5, flags):
            for col, weight in (("pass (ms)", 2.6), ("last", 1.0), ("mean", 1.0), ("min", 1.0), ("max", 1.0)):
                imgui.table_setup_column(col, imgui.TableColumnFlags_.width_stretch, weight)
            imgui.table_headers_row()
            for r in rows:
                imgui.table_next_row()
                imgui.table_next_column()
                imgui.text(r["pass"])
                for k in ("last", "mean", "min", "max"):
                    imgui.table_next_column()
                    imgui.text(ms_text(r[k]))
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text("total")
            imgui.table_next_column()
            imgui.text(ms_text(total['last']))
            imgui.table_next_column()
            imgui.text(ms_text(total['mean']))
            summary, untimed = self.frame if self.frame is not None else ({}, None)
            if summary.get("n"):
                imgui.table_next_row()
                imgui.table_next_column()
                imgui.text("frame (outer)")
                for k in ("last", "mean", "min", "max"):
                    imgui.table_next_column()
                    imgui.text(ms_text(summary[k]))
            imgui.end_table()
        summary, untimed = self.frame if self.frame is not None else ({}, None)
        if summary.get("n") and untimed is not None:
            share = untimed / summary["mean"] if summary["mean"] else 0.0
            text_disabled_wrapped(f"frame (outer): the frame's own GPU time, first command to last (timestamps); "
                                  f"untimed {untimed:.3f} ms ({share:.0%}): in no pass's scope, or the GPU idle")
        cpu = list(self.cpu_ms)
        if cpu:
            imgui.text_wrapped(f"frame CPU: {cpu[-1]:.2f} ms (mean {np.mean(cpu[-self.window:]):.2f} ms over "
                               f"{min(len(cpu), self.window)} frames)")
        mode = ("each pass alone: the frame runs slower than shown pipelined" if self.serialize
                else "pipelined: a pass counts queued work still running when it starts")
        text_disabled_wrapped(f"GPU timer queries, rolling over {self.window} frames; graph: last {self.history.maxlen} frames")
        text_disabled_wrapped(mode)
        self._plot()

    def stacked(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray, np.ndarray]], np.ndarray]:
        """x, [(pass, bottom, top)] cumulative per pass in first-seen order, and the total."""
        n = len(self.history)
        xs = np.arange(n, dtype=np.float64)
        bottom = np.zeros(n)
        bands = []
        for name in self.order:
            ys = np.array([h.get(name, 0.0) for h in self.history], np.float64)
            top = bottom + ys
            bands.append((name, bottom, top))
            bottom = top
        return xs, bands, bottom

    def _plot(self):
        if len(self.history) < 2:
            return
        xs, bands, total = self.stacked()
        width = imgui.get_content_region_avail().x
        colors = [band_color(i) for i in range(len(bands))]
        # The legend is drawn under the plot (below), not over it: ImPlot's covered the bands and
        # showed 6 of 16 passes at the panel's width.
        if implot.begin_plot("GPU ms per frame (stacked)", imgui.ImVec2(width, 180), implot.Flags_.no_legend):
            implot.setup_axes("frame", "GPU ms", implot.AxisFlags_.auto_fit, implot.AxisFlags_.auto_fit)
            for (name, lo, hi), color in zip(bands, colors):
                implot.plot_shaded(name, xs, lo, hi, spec=implot.Spec(fill_alpha=0.75, fill_color=color))
            implot.plot_line("total", xs, total, spec=implot.Spec(line_color=imgui.ImVec4(1, 1, 1, 1)))
            implot.end_plot()
        self.legend_drawn = _legend([(name, c) for (name, _, _), c in zip(bands, colors)] +
                                    [("total (line)", imgui.ImVec4(1, 1, 1, 1))], width)
        cpu = np.array(self.cpu_ms, np.float64)
        if len(cpu) >= 2 and implot.begin_plot("frame CPU ms", imgui.ImVec2(width, 110), implot.Flags_.no_legend):
            implot.setup_axes("frame", "CPU ms", implot.AxisFlags_.auto_fit, implot.AxisFlags_.auto_fit)
            implot.plot_line("cpu", np.arange(len(cpu), dtype=np.float64), cpu)
            implot.end_plot()


LEGEND_ENTRY_EM = 9.0  # a legend column's width, in font heights


def band_color(i: int) -> imgui.ImVec4:
    """The stacked graph's colour of its i-th pass: hues a golden angle apart, so 16 passes differ."""
    r, g, b = imgui.color_convert_hsv_to_rgb((i * 0.618034) % 1.0, 0.65, 0.95)
    return imgui.ImVec4(r, g, b, 1.0)


def _legend(entries, width: float) -> list[str]:
    """Every entry, a colour swatch and its name, in as many columns as ``width`` holds; the names drawn."""
    cols = max(1, int(width // (LEGEND_ENTRY_EM * imgui.get_font_size())))
    drawn = []
    if imgui.begin_table("gpu_legend", cols, imgui.TableFlags_.sizing_stretch_same):
        for name, color in entries:
            imgui.table_next_column()
            size = imgui.get_font_size() * 0.8
            imgui.color_button(f"##{name}", color, imgui.ColorEditFlags_.no_tooltip, imgui.ImVec2(size, size))
            imgui.same_line()
            imgui.text(name)
            drawn.append(name)
        imgui.end_table()
    return drawn


class ScenePanel:
    """Switch scenes live: assets/scenes/*.toml or a typed path. A scene file that does not load
    shows its error here and the current scene and settings stay."""

    def __init__(self, folder: Path = SCENE_DIR):
        self.folder = Path(folder)
        self.path_text = ""
        self.error: str | None = None

    def scenes(self) -> list[Path]:
        return sorted(self.folder.glob("*.toml")) if self.folder.is_dir() else []

    def load(self, path) -> Scene:
        scene = load_scene(path)
        self.error = None
        return scene

    def draw(self, current: Scene) -> Scene | None:
        new = None
        row = ButtonRow()
        for path in self.scenes():
            if row.button(f"open {path.stem}"):
                new = self._try(path)
        self.path_text, clicked = input_with_button("scene file", self.path_text, "open")
        if clicked and self.path_text.strip():
            new = self._try(self.path_text.strip())
        if self.error:
            error_text(self.error)
            text_disabled_wrapped(f"(kept {Path(current.path).name})")
        return new

    def _try(self, path):
        try:
            return self.load(path)
        except PsmlabError as exc:
            self.error = str(exc)
            return None


class DebugViewPanel:
    """Picks the debug view, full-window or picture-in-picture, and its slice, range and scale."""

    MODES = ("full window", "picture-in-picture")

    def __init__(self, views: dict, active: str | None = None):
        self.views = views  # name -> DebugView
        self.active = active
        self.mode = 0

    @property
    def full_window(self) -> bool:
        return self.active is not None and self.mode == 0

    def draw(self, ui, settings: Settings) -> Settings | None:
        """Returns new settings when the user asks to turn on what the view needs."""
        imgui.push_item_width(label_room(("view", "show as", "PSM slice", "layer", "range", "colour scale")))
        try:
            return self._draw(ui, settings)
        finally:
            imgui.pop_item_width()

    def _draw(self, ui, settings: Settings) -> Settings | None:
        names = ["(none)", *self.views]
        current = names.index(self.active) if self.active in self.views else 0
        changed, current = imgui.combo("view", current, names)
        if changed:
            self.active = None if current == 0 else names[current]
        _, self.mode = imgui.combo("show as", self.mode, list(self.MODES))
        view = self.views.get(self.active)
        if view is None:
            return None
        imgui.text_wrapped(view.spec.doc)
        imgui.text_wrapped(view.status)
        missing = view.spec.missing(settings)
        if view.image is None or missing:
            if missing:
                text_disabled_wrapped("needs " + ", ".join(f"{k} = {v}" for k, v in missing.items()))
            if missing and imgui.button("enable what it needs"):
                out = settings.copy()
                out.update(missing, "debug view")
                return out
        if view.slice_count > 1:
            psm = view.spec.layout == LAYOUT_PSM_SLICE
            _, view.slice = imgui.slider_int("PSM slice" if psm else "layer", view.slice, 0, view.slice_count - 1,
                                             "%d (0: nearest the light)" if psm else "%d")
        if view.spec.value != VALUE_VECTOR:
            spec = view.spec
            _, (view.lo, view.hi) = imgui.drag_float2("range", [view.lo, view.hi], (spec.range_max - spec.range_min) / 500,
                                                     spec.range_min, spec.range_max, "%.3g")
            _, cm = imgui.combo("colour scale", COLORMAPS.index(view.colormap), list(COLORMAPS))
            view.colormap = COLORMAPS[cm]
            if view.legend is not None and view.image is not None:
                imgui.text(f"{view.lo:.3g}")
                imgui.same_line()
                ui.image(view.legend, (max(imgui.get_content_region_avail().x - 60, 40), 14))
                imgui.same_line()
                imgui.text(f"{view.hi:.3g}")
                if view.spec.optical_depth_setting:
                    text_disabled_wrapped("value: transmittance (optical depth formats shown as exp(-tau))")
        return None


def draw_help(keys):
    imgui.text_wrapped("Mouse: left drag orbits, right drag pans, wheel zooms (outside the panel).")
    for key, what in keys:
        imgui.bullet()
        imgui.text_wrapped(f"{key}: {what}")
    text_disabled_wrapped("Hover a setting for its key, meaning and allowed values; ctrl+click a slider to type.")


def error_text(text: str):
    """An error message, wrapped to the panel (shader logs are long)."""
    imgui.push_style_color(imgui.Col_.text, ERROR_COLOR)
    imgui.text_wrapped(text)
    imgui.pop_style_color()


def warning_text(text: str):
    """A warning (not an error: the frame rendered, and lost something), wrapped to the panel."""
    imgui.push_style_color(imgui.Col_.text, WARNING_COLOR)
    imgui.text_wrapped(text)
    imgui.pop_style_color()


def draw_errors(errors: list[str]):
    for e in errors:
        error_text(e)

