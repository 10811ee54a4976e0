"""The window's compare mode: a second settings set B beside the live one A (app/compare.py).

``CompareMode`` owns side B (its renderer, with its own GPU resources) and borrows the viewer's
renderer as side A, so both render from the same scene, camera and time every frame. The
viewport shows A | B split at a draggable divider, B - A on the diverging colour scale, or A
and B in turn (flicker). The panel section edits B with the same controls as A's (keys where B
differs are highlighted), shows both timing tables side by side, both particle-shadow memories
(and why B was refused when it does not fit the budget beside A), and each side's error against
the exact references for the frame they were asked at (its time, settings and camera frozen,
so they appear while the scene animates), computed one step a frame with a progress bar, then
cached while neither side changes. Keys: X swaps A and B (and every number with its side), K
copies B into A.
"""
from __future__ import annotations

import numpy as np

from app.compare import DEFAULT_DIFF_SCALE, ERROR_STEPS, Compare, FrozenState
from app.errors import PsmlabError
from app.shadows.technique import MIB

MODES = ("split", "diff", "flicker")
FLICKER_PERIOD_S = 0.5
DIVIDER_GRAB_PX = 8  # how near the divider a press grabs it (UI pixels)


class CompareMode:
    def __init__(self, ctx):
        self.ctx = ctx
        self.cmp: Compare | None = None
        self.mode = "split"
        self.divider = 0.5
        self.scale = DEFAULT_DIFF_SCALE
        self.error: str | None = None  # why B's last change was refused
        self.progress: tuple[int, int] | None = None  # (steps done, steps) of the errors in work
        self._steps = None
        self.last_errors: dict | None = None  # {'a': SideErrors, 'b': SideErrors} of the last computation
        self.errors_state: FrozenState | None = None  # the frame last_errors are for
        self._asked: FrozenState | None = None  # the frame of the errors in work
        self._clock_s = 0.0
        self._texture = None
        self.dragging_divider = False

    @property
    def on(self) -> bool:
        return self.cmp is not None

    # -- B's life -----------------------------------------------------------------------------
    def start(self, renderer_a, scene, b_settings=None) -> None:
        """Compare mode on, B from ``b_settings`` (A's settings when None)."""
        self.stop()
        b = (b_settings or renderer_a.settings).copy()
        try:
            self.cmp = Compare(self.ctx, scene, renderer_a.settings, b, a_renderer=renderer_a)
            self._good_b = self.cmp.b.settings  # the last B that rendered (the first is assumed to)
            self.error = None
        except PsmlabError as exc:
            self.error = str(exc)

    def stop(self) -> None:
        if self.cmp is not None:
            self.cmp.release()
        self.cmp = None
        self._steps = self.progress = self.last_errors = self.errors_state = self._asked = None
        self._release_texture()

    def set_b(self, settings) -> bool:
        """B's new settings; a refusal (the memory budget beside A) keeps the old ones."""
        try:
            self.cmp.set_b(settings)
            self.error = None
            return True
        except PsmlabError as exc:
            self.error = str(exc)
            return False

    def swap(self, a_live):
        """Swap A and B: B takes A's live settings; returns A's new ones (B's) for the store.
        Every number goes with its side: the renderers trade their GPU timers (the means of a
        side's settings stay that side's), and the errors (done or in work) trade columns."""
        a, b = self.cmp.a, self.cmp.b
        new_a = b.settings.copy()
        b.settings = a_live.copy()  # the two fitted beside each other already
        a.timers, b.timers = b.timers, a.timers
        if self.last_errors is not None:
            self.last_errors = {"a": self.last_errors["b"], "b": self.last_errors["a"]}
            self.errors_state = self.errors_state.swapped()
        if self._asked is not None:
            self._asked = self._asked.swapped()
            self._steps = self.cmp.error_steps(self._asked)  # the steps done are cached: not redone
        return new_a

    def keep(self):
        """A's new settings: a copy of B's ("keep this")."""
        return self.cmp.b.settings.copy()

    def switch_scene(self, scene) -> None:
        """The viewer switched A's scene: B takes it too, its [settings] over B's."""
        b = self.cmp.b.settings.copy()
        b.update(scene.settings)
        self.cmp.set_scene(scene, reset_camera=False)
        self.set_b(b)

    def hot_reload(self) -> list:
        """Reload B's changed shaders (A's are the viewer's)."""
        return self.cmp.b.shaders.reload_changed() if self.on else []

    # -- the frame ---------------------------------------------------------------------------
    def render(self, t: float, dt: float):
        """B at A's time; a refusal from B's settings keeps the last good ones (like A's store)."""
        self._clock_s += dt
        try:
            frame = self.cmp.render_b(t)
        except PsmlabError as exc:
            self.error = f"B: {exc} (kept B's last settings that rendered)"
            self.cmp.b.settings = self._good_b
            frame = self.cmp.render_b(t)
        self._good_b = self.cmp.b.settings
        return frame

    def image_view(self) -> str:
        if self.mode == "flicker":
            return "b" if int(self._clock_s / FLICKER_PERIOD_S) % 2 else "a"
        return self.mode

    def texture(self):
        """The viewport's image for this frame as a texture (bottom row first, as GL stores it)."""
        rgb = self.cmp.image(self.image_view(), self.divider, self.scale)
        h, w = rgb.shape[:2]
        if self._texture is None or self._texture.size != (w, h):
            self._release_texture()
            self._texture = self.ctx.texture((w, h), 3)
        self._texture.write(np.ascontiguousarray(rgb[::-1]).tobytes())
        return self._texture

    def _release_texture(self):
        if self._texture is not None:
            self._texture.release()
        self._texture = None

    # -- the divider -------------------------------------------------------------------------
    def press(self, x: float, y: float, rect) -> bool:
        """A press near the divider of the shown split image grabs it; True when it did."""
        rx, ry, rw, rh = rect
        line = rx + self.divider * rw
        self.dragging_divider = (self.on and self.mode == "split" and abs(x - line) <= DIVIDER_GRAB_PX
                                 and ry <= y <= ry + rh)
        return self.dragging_divider

    def drag(self, x: float, rect) -> None:
        rx, _, rw, _ = rect
        self.divider = float(np.clip((x - rx) / max(rw, 1.0), 0.0, 1.0))

    def release(self) -> None:
        self.dragging_divider = False

    # -- numbers -----------------------------------------------------------------------------
    def ask_errors(self) -> None:
        """Start computing both sides' errors for this frame: its time, settings and camera are
        frozen for the computation, so the scene may animate on meanwhile."""
        self._asked = self.cmp.freeze()
        self._steps = self.cmp.error_steps(self._asked)
        self.progress = (0, len(ERROR_STEPS))

    def step_errors(self) -> None:
        """One step of the errors in work (call once a frame, before the frame's render: a step
        may render a side at the frozen frame)."""
        if self._steps is None:
            return
        try:
            self.progress = next(self._steps)
        except StopIteration:
            self._steps = self.progress = None
            self.errors_state, self._asked = self._asked, None
            self.last_errors = self.cmp.cached_errors(self.errors_state)
        except PsmlabError as exc:
            self.error = f"errors: {exc}"
            self._steps = self.progress = self._asked = None

    def errors_standing(self) -> str | None:
        """How the last errors stand against now: 'current' (same settings, time and camera),
        'moved' (only the scene time moved on: they are the errors of the frame asked for), or
        'stale' (a side's settings or the camera changed since); None before any."""
        if self.last_errors is None:
            return None
        if self.cmp.errors_cached(self.errors_state) and self.errors_current():
            return "current"
        now = self.cmp.freeze()
        st = self.errors_state
        same = (_without_time(now.a) == _without_time(st.a) and _without_time(now.b) == _without_time(st.b)
                and self.cmp._error_key(now.a, now.camera)[2:] == self.cmp._error_key(st.a, st.camera)[2:])
        return "moved" if same else "stale"

    def errors_current(self) -> bool:
        """The last errors are for the settings, time and camera of both sides now."""
        return self.last_errors is not None and self.cmp.errors_cached() and \
            self.cmp.cached_errors() == self.last_errors

    def memory_lines(self) -> list[str]:
        mem = self.cmp.memory()
        budget = self.cmp.a.settings["psm.memory_budget_mb"]
        return [f"particle-shadow memory: A {_mib(mem['a'])}, B {_mib(mem['b'])}, "
                f"together {_mib((mem['a'] or 0) + (mem['b'] or 0))} of A's budget {budget} MiB"]

    def timing_rows(self) -> list[tuple[str, float | None, float | None]]:
        """(pass, A mean ms, B mean ms) in A's order, then B's passes A has not run; 'total' last."""
        t = self.cmp.timings()
        a = {r["pass"]: r["mean"] for r in t["a"]}
        b = {r["pass"]: r["mean"] for r in t["b"]}
        names = list(a) + [n for n in b if n not in a]
        rows = [(n, a.get(n), b.get(n)) for n in names]
        rows.append(("total", sum(v for v in a.values() if v is not None), sum(v for v in b.values() if v is not None)))
        return rows


def _without_time(settings) -> dict:
    d = settings.as_dict()
    d.pop("render.time")
    return d


def _mib(n) -> str:
    return "-" if n is None else f"{n / MIB:.1f} MiB"
