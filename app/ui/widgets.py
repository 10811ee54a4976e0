"""One Dear ImGui control per setting, chosen from the schema (app.settings.SCHEMA) by kind.

A widget turns what its ImGui control returned (``raw``) into a candidate value with
``write(raw)``; the panel passes that through ``Setting.parse``, so an edit is always a valid
value. ``write`` clamps and rounds in Python doubles because ImGui sliders work in float32
(float32(1e-4) < 1e-4 would otherwise be refused at the bottom of particles.radius).
``domain()`` lists the extremes an ImGui control can return (the tests write each one).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from imgui_bundle import imgui

from app import math3d
from app.profile import value_text
from app.settings import Setting
from app.ui.fit import text_disabled_wrapped

SIZE_PRESETS = ((1280, 720), (1920, 1200), (2560, 1600))
FOLLOW_WINDOW = "window size"
CUSTOM = "custom"
_SLIDER_INT_LIMIT = 2**30 - 1


def wide_range(lo: float, hi: float) -> bool:
    """Log-scale sliders where the range spans three decades or more."""
    if lo > 0:
        return hi / lo >= 1000.0
    return lo == 0 and hi >= 10_000


class Slider:
    def __init__(self, s: Setting):
        self.s = s
        self.integer = s.kind == "int"
        self.log = wide_range(float(s.lo), float(s.hi))
        # ImGui's integer sliders assert on ranges beyond +-2^30 (particles.seed): type those.
        self.typed = self.integer and max(abs(int(s.lo)), abs(int(s.hi))) > _SLIDER_INT_LIMIT

    def draw(self, label: str, value) -> tuple[bool, Any]:
        flags = imgui.SliderFlags_.logarithmic if self.log else 0
        if self.typed:
            return imgui.input_int(label, int(value))
        if self.integer:
            return imgui.slider_int(label, int(value), int(self.s.lo), int(self.s.hi), flags=flags)
        return imgui.slider_float(label, float(value), float(self.s.lo), float(self.s.hi), format="%.4g", flags=flags)

    def write(self, raw):
        lo, hi = self.s.lo, self.s.hi
        if self.integer:
            return int(min(max(int(round(float(raw))), int(lo)), int(hi)))
        return float(min(max(float(raw), float(lo)), float(hi)))

    def domain(self) -> list:
        lo, hi = float(self.s.lo), float(self.s.hi)
        f32 = [float(np.float32(lo)), float(np.float32(hi))]  # what a float32 slider really returns
        mid = math.sqrt(lo * hi) if self.log and lo > 0 else (lo + hi) / 2
        return [lo, hi, mid, *f32]


class Checkbox:
    def __init__(self, s: Setting):
        self.s = s

    def draw(self, label, value):
        return imgui.checkbox(label, bool(value))

    def write(self, raw):
        return bool(raw)

    def domain(self):
        return [False, True]


class Combo:
    def __init__(self, s: Setting):
        self.s = s
        self.labels = [str(c) for c in s.choices]

    def draw(self, label, value):
        current = self.labels.index(str(value))
        return imgui.combo(label, current, self.labels)

    def write(self, raw: int):
        return self.s.choices[int(raw)]

    def domain(self):
        return list(range(len(self.s.choices)))


class AutoCombo(Combo):
    """A path key (app/profile.py): ``auto`` first, then its values (a bool's as false / true)."""

    def __init__(self, s: Setting):
        self.s = s
        self.values = ["auto", *(c for c in ((False, True) if s.kind == "bool" else s.choices) if c != "auto")]
        self.labels = [value_text(v) for v in self.values]

    def draw(self, label, value):
        return imgui.combo(label, self.labels.index(value_text(value)), self.labels)

    def write(self, raw: int):
        return self.values[int(raw)]

    def domain(self):
        return list(range(len(self.values)))


class SizePicker:
    """render.size: the window's own size, a preset of the talk's resolutions, or custom WxH.

    ``raw`` is (option index, (w, h) custom, (w, h) of the window). Following the window is
    a state of the panel (``follow_window``): the window then sets render.size every resize.
    """

    def __init__(self, s: Setting):
        self.s = s
        self.options = [FOLLOW_WINDOW, *(f"{w}x{h}" for w, h in SIZE_PRESETS), CUSTOM]
        self.follow_window = True
        self.custom = None

    def option_of(self, value) -> int:
        if self.follow_window:
            return 0
        value = tuple(value)
        return 1 + SIZE_PRESETS.index(value) if value in SIZE_PRESETS else len(self.options) - 1

    def draw(self, label, value, window_size=(1280, 720)):
        option = self.option_of(value)
        changed, option = imgui.combo(label, option, self.options)
        custom = self.custom or tuple(value)
        if self.options[option] == CUSTOM:
            c2, wh = imgui.input_int2(f"W x H##{label}", list(custom))
            changed |= c2
            custom = tuple(wh)
        return changed, (option, custom, tuple(window_size))

    def write(self, raw):
        option, custom, window_size = raw
        name = self.options[int(option)]
        self.follow_window = name == FOLLOW_WINDOW
        lo, hi = int(self.s.lo), int(self.s.hi)
        if name == FOLLOW_WINDOW:
            w, h = window_size
        elif name == CUSTOM:
            w, h = custom
        else:
            w, h = SIZE_PRESETS[int(option) - 1]
        out = (min(max(int(w), lo), hi), min(max(int(h), lo), hi))
        if name == CUSTOM:
            self.custom = out
        return out

    def domain(self):
        lo, hi = int(self.s.lo), int(self.s.hi)
        return [(i, c, win) for i in range(len(self.options))
                for c in ((lo - 5, hi + 5), (640, 400)) for win in ((0, 0), (800, 600))]


class DirectionAngles:
    """A direction as the sun's azimuth and elevation (app.math3d.spherical_direction)."""

    def __init__(self, s: Setting):
        self.s = s

    def draw(self, label, value):
        az, el = math3d.direction_angles(value)
        c1, az = imgui.slider_float(f"azimuth (deg)##{label}", az, -180.0, 180.0, format="%.1f")
        c2, el = imgui.slider_float(f"elevation (deg)##{label}", el, -90.0, 90.0, format="%.1f")
        return c1 or c2, (az, el)

    def write(self, raw):
        az, el = raw
        az = min(max(float(az), -180.0), 180.0)
        el = min(max(float(el), -90.0), 90.0)
        return tuple(float(c) for c in math3d.spherical_direction(az, el))

    def domain(self):
        return [(az, el) for az in (-180.0, 0.0, 37.5, 180.0) for el in (-90.0, -30.0, 0.0, 45.0, 90.0)]


class Nullable:
    """Keys whose default is 'as the scene says': an 'override scene' checkbox, then the control.

    ``raw`` is (override, inner raw); turning the override on starts from the scene's value.
    """

    def __init__(self, inner):
        self.inner = inner
        self.s = inner.s

    def draw(self, label, value, scene_value):
        changed, override = imgui.checkbox(f"override scene##{label}", value is not None)
        if not override:
            imgui.same_line()
            text_disabled_wrapped(f"{self.s.key.split('.', 1)[1]}: {format_value(scene_value)} (scene)")
            return changed, (False, None)
        imgui.indent()
        shown = value if value is not None else scene_value
        if shown is None:
            shown = self.inner.write(self.inner.domain()[0])
        c2, raw = self.inner.draw(label, shown)
        imgui.unindent()
        if changed and not c2:  # just switched on: start at the scene's value
            raw = self.inner.domain()[0] if scene_value is None else _raw_of(self.inner, scene_value)
        return changed or c2, (True, raw)

    def write(self, raw):
        override, inner = raw
        return self.inner.write(inner) if override else None

    def domain(self):
        return [(False, None)] + [(True, r) for r in self.inner.domain()]


def _raw_of(widget, value):
    """The raw control state that shows ``value`` (for starting an override at the scene value)."""
    if isinstance(widget, Combo):
        return widget.labels.index(str(value)) if str(value) in widget.labels else 0
    if isinstance(widget, DirectionAngles):
        return math3d.direction_angles(value)
    return value


def format_value(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple) and len(v) == 3:
        return "(" + ", ".join(f"{c:.3g}" for c in v) + ")"
    if isinstance(v, tuple) and len(v) == 2:
        return f"{v[0]}x{v[1]}"
    return str(v)


_BY_KIND = {"int": Slider, "float": Slider, "bool": Checkbox, "choice": Combo, "size": SizePicker,
            "vec3": DirectionAngles}


def widget_for(s: Setting):
    if s.auto:
        return AutoCombo(s)
    try:
        widget = _BY_KIND[s.kind](s)
    except KeyError:
        raise TypeError(f"setting '{s.key}': no widget for kind '{s.kind}'") from None
    return Nullable(widget) if s.nullable else widget
