"""The window's compare-mode state (app/ui/compare_mode.py) without a window: the divider, the
errors computed step by step and then cached, refusals that keep B, flicker, timings."""
from __future__ import annotations

import pytest

import app.compare as compare_module
from app.ui.compare_mode import DIVIDER_GRAB_PX, FLICKER_PERIOD_S, CompareMode
from tests.conftest import small_settings


@pytest.fixture
def mode(ctx, default_scene, make_renderer):
    a = make_renderer(default_scene, small_settings(default_scene, **{"ssao.blur": False, "psm.voxelize": "compute"}))
    m = CompareMode(ctx)
    b = a.settings.copy()
    b.set("ssao.interleave", 2)
    m.start(a, default_scene, b)
    a.render()
    m.render(a.last_frame.time, 0.0)
    yield m
    m.stop()


def test_divider_is_grabbed_near_its_line_and_follows_the_drag(mode):
    rect = (100.0, 50.0, 400.0, 200.0)  # the shown image, UI coordinates
    assert not mode.press(100 + 200 + DIVIDER_GRAB_PX + 2, 120, rect)
    assert mode.press(100 + 200 + DIVIDER_GRAB_PX - 1, 120, rect)
    mode.drag(100 + 100, rect)
    assert mode.divider == pytest.approx(0.25)
    mode.drag(-50, rect)
    assert mode.divider == 0.0
    mode.release()
    assert not mode.dragging_divider
    mode.mode = "diff"  # no divider to grab outside the split view
    assert not mode.press(100 + 0.0 * 400, 120, rect)


def test_errors_step_by_step_then_cached(mode, monkeypatch):
    calls = []
    real = compare_module.psm_error
    monkeypatch.setattr(compare_module, "psm_error", lambda *a: calls.append(1) or real(*a))
    mode.ask_errors()
    seen = []
    while mode.progress is not None:
        mode.step_errors()
        if mode.progress is not None:
            seen.append(mode.progress)
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert len(calls) == 2 and mode.errors_current()
    a, b = mode.last_errors["a"], mode.last_errors["b"]
    assert a.psm["receivers_rmse"] == b.psm["receivers_rmse"]  # same PSM settings on both sides
    assert a.ao_mean_abs != b.ao_mean_abs  # 4x4 against 2x2 interleaving
    mode.ask_errors()
    while mode.progress is not None:
        mode.step_errors()
    assert len(calls) == 2  # nothing changed: all from the cache
    mode.cmp.a.camera.yaw_deg += 10.0
    assert not mode.errors_current()


def test_b_over_the_budget_is_refused_with_a_message_and_kept(mode):
    big = mode.cmp.b.settings.copy()
    big.update({"psm.resolution": 1024, "psm.depth": 512})
    assert not mode.set_b(big)
    assert "B does not fit the memory budget beside A" in mode.error
    assert mode.cmp.b.settings["psm.resolution"] == 64
    line = mode.memory_lines()[0]
    # 64x64x(16 + 1 coverage) RGBA8 + a 64^3 r32ui accumulator + masks: about 1.28 MiB a side
    per_side = (64 * 64 * 17 * 4 + 64 ** 3 * 4) / 2 ** 20
    assert f"A {per_side:.1f} MiB, B {per_side:.1f} MiB" in line and "budget 1024 MiB" in line


def test_a_render_refusal_of_b_rolls_back(mode, monkeypatch):
    good = mode.cmp.b.settings
    bad = good.copy()
    bad.set("psm.memory_budget_mb", 1)  # B's own budget refuses its PSM when it is built
    bad.set("psm.resolution", 256)
    mode.cmp.b.settings = bad
    frame = mode.render(0.0, 0.0)
    assert "B: " in mode.error and "kept B's last settings" in mode.error
    assert mode.cmp.b.settings is good and frame.settings["psm.resolution"] == 64


def test_flicker_alternates_a_and_b(mode):
    mode.mode = "flicker"
    shown = []
    for _ in range(4):
        shown.append(mode.image_view())
        mode.render(0.0, FLICKER_PERIOD_S)
    assert shown == ["a", "b", "a", "b"]


def test_timing_rows_hold_both_sides(ctx, mode):
    for _ in range(3):
        mode.cmp.a.render()
        mode.render(0.0, 0.0)
    ctx.finish()
    for r in (mode.cmp.a, mode.cmp.b):
        r.timers.drain()
    rows = mode.timing_rows()
    names = [r[0] for r in rows]
    assert names[-1] == "total" and "geometry" in names
    by_name = {r[0]: r for r in rows}
    assert by_name["geometry"][1] is not None and by_name["geometry"][2] is not None
    assert by_name["total"][1] == pytest.approx(sum(r[1] for r in rows[:-1] if r[1] is not None))


def test_swap_and_keep_give_the_store_new_a_settings(mode):
    a_live = mode.cmp.a.settings
    new_a = mode.swap(a_live)
    assert new_a["ssao.interleave"] == 2 and mode.cmp.b.settings["ssao.interleave"] == 4
    assert mode.keep() == mode.cmp.b.settings


def test_start_refused_stays_off(ctx, default_scene, make_renderer):
    a = make_renderer(default_scene, small_settings(default_scene, **{"psm.memory_budget_mb": 2}))
    a.render()
    b = a.settings.copy()
    b.update({"psm.resolution": 256, "psm.depth": 256})
    m = CompareMode(ctx)
    m.start(a, default_scene, b)
    assert not m.on and m.cmp is None and "does not fit" in m.error
