"""The window's settings: the live ones, the last ones that rendered, and why a change was refused.

User errors never end the session. A change the GPU refuses (a PSM over the memory budget, say)
raises PsmlabError from the render; ``SettingsStore.render`` then rolls the live settings back to
the last good ones, renders those, and keeps the refusal's message for the panel until the
user changes something again. Settings objects are never edited in place: every change is a
new copy, so the last good settings cannot change under the store.
"""
from __future__ import annotations

from app.errors import PsmlabError
from app.settings import SCHEMA_BY_KEY, Settings


class SettingsStore:
    def __init__(self, settings: Settings):
        self.live = settings.copy()
        self.good = self.live  # the last settings that rendered (the first are assumed to)
        self.error: str | None = None  # why the last change was refused; None after a new one

    def change(self, settings: Settings) -> None:
        """The user's new settings (a panel, a preset, a key); clears the last refusal's message."""
        self.live = settings
        self.error = None

    def set(self, key: str, value, source: str = "window") -> None:
        """One key changed by the window itself (scene time, render size): no message is cleared."""
        s = self.live.copy()
        s.set(key, value, source)
        self.live = s

    def render(self, render):
        """``render(settings)``'s result for the live settings, or, when it raises PsmlabError, for
        the last good ones (the message is kept in ``error``). A refusal of those raises."""
        try:
            result = render(self.live)
        except PsmlabError as exc:
            self.error = f"{exc} (kept the last settings that rendered)"
            self.live = self.good.copy()
            return render(self.live)
        self.good = self.live
        return result


TIME_MAX_S = SCHEMA_BY_KEY["render.time"].hi  # render.time's largest value, from the schema


class SceneClock:
    """The window's scene time. While render.animate is on it advances with each frame's dt and
    is written to render.time; a render.time that is not the one it wrote last (the panel's
    slider, a loaded preset) moves the clock there, and animation carries on from that time.
    Off, it follows render.time."""

    def __init__(self, t: float):
        self.t = float(t)
        self._written = self.t

    def advance(self, store: SettingsStore, dt: float) -> float:
        live = float(store.live["render.time"])
        if live != self._written:  # an edit of the time itself
            self.t = live
        if store.live["render.animate"]:
            self.t = min(self.t + dt, TIME_MAX_S)
            store.set("render.time", self.t)
        else:
            self.t = live
        self._written = float(store.live["render.time"])
        return self.t
