"""SettingsStore: a refused change rolls back to the last good settings and keeps its message."""
from __future__ import annotations

import pytest

from app.errors import PsmlabError
from app.settings import Settings
from app.ui.settings_store import SettingsStore


class FakeRenderer:
    """Refuses any settings whose psm.resolution is over ``limit`` (as a GPU over its memory budget)."""

    def __init__(self, limit: int):
        self.limit = limit
        self.rendered: list[int] = []

    def __call__(self, settings):
        res = settings["psm.resolution"]
        if res > self.limit:
            raise PsmlabError(f"psm.resolution = {res}: over the budget")
        self.rendered.append(res)
        return ("frame", res)


def _with(settings, **values):
    out = settings.copy()
    out.update({k.replace("__", "."): v for k, v in values.items()})
    return out


@pytest.fixture
def start():
    s = Settings()
    s.set("psm.resolution", 64)
    return s


def test_a_good_change_becomes_the_new_last_good(start):
    store, render = SettingsStore(start), FakeRenderer(limit=128)
    assert store.render(render) == ("frame", 64)
    new = _with(start, psm__resolution=128)
    store.change(new)
    assert store.render(render) == ("frame", 128)
    assert store.good is new and store.live is new and store.error is None
    assert render.rendered == [64, 128]


def test_a_refused_change_keeps_the_last_good_settings_and_the_message(start):
    store, render = SettingsStore(start), FakeRenderer(limit=128)
    store.render(render)
    store.change(_with(start, psm__resolution=256))
    assert store.render(render) == ("frame", 64)  # this frame shows the last good settings
    assert store.live["psm.resolution"] == 64 and store.good["psm.resolution"] == 64
    assert "psm.resolution = 256" in store.error and "kept the last settings" in store.error
    # The message stays while the rolled-back settings render, and while the window itself sets keys.
    store.set("render.time", 2.5)
    assert store.render(render) == ("frame", 64)
    assert "psm.resolution = 256" in store.error
    assert store.good["render.time"] == 2.5
    # The user's next change clears it.
    store.change(_with(store.live, psm__resolution=32))
    assert store.error is None
    assert store.render(render) == ("frame", 32)
    assert render.rendered == [64, 64, 64, 32]


def test_the_last_good_settings_cannot_change_under_the_store(start):
    store, render = SettingsStore(start), FakeRenderer(limit=128)
    store.render(render)
    good = store.good
    store.set("psm.resolution", 256)
    assert good["psm.resolution"] == 64  # set() made a copy
    start.set("psm.resolution", 512)
    assert store.live["psm.resolution"] == 256 and good["psm.resolution"] == 64  # the store copied its input


def test_a_refusal_of_the_last_good_settings_raises(start):
    store = SettingsStore(start)
    with pytest.raises(PsmlabError, match="over the budget"):
        store.render(FakeRenderer(limit=32))


def test_the_scene_clock_runs_while_animating_and_an_edit_of_the_time_moves_it():
    from app.ui.settings_store import SceneClock

    dt = 0.25  # exact in binary: the sums below are exact
    store = SettingsStore(_with(Settings(), render__animate=True, render__time=1.0))
    clock = SceneClock(store.live["render.time"])
    assert [clock.advance(store, dt) for _ in range(3)] == [1.25, 1.5, 1.75]
    assert store.live["render.time"] == 1.75
    store.change(_with(store.live, render__time=5.0))  # the panel's slider (or a preset) while animating
    assert clock.advance(store, dt) == 5.25 and store.live["render.time"] == 5.25
    store.change(_with(store.live, render__animate=False, render__time=2.0))  # paused: the slider is the time
    assert clock.advance(store, dt) == clock.advance(store, dt) == 2.0
    store.change(_with(store.live, render__animate=True))  # and it carries on from there
    assert clock.advance(store, dt) == 2.25
