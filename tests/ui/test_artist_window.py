"""Issue 35, "the window as an artist meets it", under Xvfb: the real Viewer driven by events
(tests/ui/artist_session.py through tests/ui/window_driver.py: pyglet's mouse, wheel and key
handlers, the panel's items clicked where they were drawn), checked on what it drew: the
texts and numbers the panel showed, the windows' rectangles and the window's pixels."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from app import ROOT
from tests.ui.test_window import dark_grey, display, load  # noqa: F401 (display: a fixture)

pytestmark = pytest.mark.window


def _session(display, tmp_path_factory, name):
    out = tmp_path_factory.mktemp(name)
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "tests.ui.artist_session", name, str(out)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads((out / f"{name}.json").read_text()), out


@pytest.fixture(scope="module")
def compare(display, tmp_path_factory):
    return _session(display, tmp_path_factory, "compare")


@pytest.fixture(scope="module")
def views(display, tmp_path_factory):
    return _session(display, tmp_path_factory, "views")


@pytest.fixture(scope="module", params=["ssao", "ssao_before_35"])
def ssao(display, tmp_path_factory, request):
    return request.param, _session(display, tmp_path_factory, request.param)


@pytest.fixture(scope="module", params=["panel_1280", "panel_960"])
def panel(display, tmp_path_factory, request):
    return _session(display, tmp_path_factory, request.param)


def _t(header: str) -> float:
    return float(header.split("t = ")[1].split(" s")[0])


def _viewport(layout):
    x, y, w, h = layout["shown"]
    return int(round(x)), int(round(y)), int(round(w)), int(round(h))


def _label_box(img, x0, x1, y0, y1):
    """A side's label: a black box with white text in it, inside [x0, x1) x [y0, y1)."""
    area = img[y0:y1, x0:x1]
    black = (area.max(axis=2) < 12).mean()
    white = (area.min(axis=2) > 230).sum()
    return black, white


# -- item 1 -------------------------------------------------------------------------------------
def test_errors_appear_for_the_frame_asked_for_while_the_scene_animates(compare):
    seen, _ = compare
    assert seen["error_frames"] < 30, "the errors never showed"
    texts = seen["errors_texts"]
    # The scene went on animating while they computed...
    assert _t(seen["errors_header"]) > _t(seen["asked_header"]) > _t(seen["header_before"])
    # ...and the numbers are those of the frame asked for, said so.
    t = seen["frozen_time"]
    assert _t(seen["asked_header"]) <= t <= _t(seen["errors_header"])
    status = [s for s in texts if s.startswith("errors of the frame at")]
    assert status and f"t = {t:.2f} s" in status[0] and "animated on" in status[0]
    assert not any("earlier state" in s for s in texts)
    cells = seen["error_cells"]
    for label, (a, b) in cells.items():
        assert a != "-" and b != "-", (label, a, b)
    # A's PSM error recomputed on its own for that time: the number shown. B has no particle shadow.
    assert cells["PSM RMSE, receivers"][0] == f"{seen['psm_error_at_frozen_time']:.4f}"
    assert float(cells["PSM RMSE, receivers"][0]) < float(cells["PSM RMSE, receivers"][1])
    # Bringing the button into view with the wheel over the panel moved no camera.
    assert seen["camera_after_panel_wheel"] == seen["start"]["camera"]


# -- item 2 -------------------------------------------------------------------------------------
def test_space_pauses_both_sides_and_is_no_difference(compare):
    seen, _ = compare
    p, later = seen["paused"], seen["paused_later"]
    assert p["a_animate"] is False and p["b_animate"] is False
    assert p["a_time"] == p["b_time"] == later["a_time"] == later["b_time"]
    differs = [s for s in seen["paused_texts"] if s.startswith("B differs from A in:")]
    assert differs == ["B differs from A in: psm.mode"]


# -- item 3 -------------------------------------------------------------------------------------
def test_the_split_covers_only_the_viewport_and_names_its_sides(compare):
    seen, out = compare
    layout = seen["start"]
    px, py, pw, ph = layout["panel"]
    x, y, w, h = _viewport(layout)
    assert x == int(px + pw) and (x + w, h) == tuple(layout["window"])  # right of the panel, to the window's edge
    assert layout["render_size"] == [w, h]  # rendered at the viewport's size, shown 1:1
    img = load(out / "compare_split.png")
    line = x + int(round(0.5 * w)) - 1  # the divider at 0.50 of the viewport
    column = img[y:y + h - 30, line]
    assert (column == 255).all()
    half = layout["window"][0] // 2 - 1
    assert not (img[y:y + h - 30, half] == 255).all()  # no line where half the window would put it
    # 'A' at the bottom left of the viewport, 'B' at its bottom right: black boxes with white text.
    for x0, x1 in ((x, x + 40), (x + w - 40, x + w)):
        black, white = _label_box(img, x0, x1, h - 30, h)
        assert black > 0.1 and white >= 4, (x0, black, white)
    # In the viewport's middle, along the bottom, no such box (the labels are where they belong).
    black, _ = _label_box(img, x + w // 4, x + w // 4 + 40, h - 30, h)
    assert black < 0.02


def test_the_diff_view_is_named_and_the_divider_value_is_beside_its_slider(compare):
    seen, out = compare
    img = load(out / "compare_diff.png")
    x, y, w, h = _viewport(seen["diff"])
    black, white = _label_box(img, x, x + 70, h - 30, h)  # 'B - A'
    assert black > 0.1 and white >= 8
    # The divider's value is in the slider's label beside it; the slider's frame draws no text
    # (a format of ""), so nothing sits under its grab; the hint is a line of its own.
    label, fmt = seen["divider_slider"]
    assert label.startswith("divider 0.50") and fmt == ""
    assert any(s.startswith("or drag the line") for s in seen["start_texts"])


# -- item 4 -------------------------------------------------------------------------------------
def test_compare_from_a_debug_view_shows_the_split_and_says_where_the_view_went(views):
    seen, out = views
    assert seen["compare_on"]
    assert "debug view: ao (A)###debug view: ao" in seen["windows"]
    assert "compare mode has the viewport (A | B); this view is side A's" in seen["texts"]
    img = load(out / "view_compare.png")
    x, y, w, h = _viewport(seen["after"])
    line = x + int(round(0.5 * w)) - 1
    pip = seen["window_rects"]["debug view: ao (A)###debug view: ao"]
    assert pip[0] + pip[2] <= x + w + 1 and pip[1] + pip[3] < h - 60  # the view beside, over B's top right
    below_pip = int(pip[1] + pip[3]) + 2
    assert (img[below_pip:h - 30, line] == 255).all()  # the split's divider: compare has the viewport
    # The scene, not the AO buffer's grey: the sky's blue at A's top left.
    sky = img[10:50, x + 10:x + 60]
    assert (sky[..., 2] > sky[..., 0] + 10).mean() > 0.5
    for x0, x1 in ((x, x + 40), (x + w - 40, x + w)):
        black, white = _label_box(img, x0, x1, h - 30, h)
        assert black > 0.1 and white >= 4


# -- item 5 -------------------------------------------------------------------------------------
def test_after_a_swap_every_number_follows_its_side(compare):
    seen, _ = compare
    before, after = seen["timings_before"], seen["timings_after"]
    psm_rows = [name for name, (a, b) in before.items() if a != "-" and b == "-" and name.startswith(("psm.", "particles.fit"))]
    assert psm_rows, before  # A has a particle shadow, B (psm.mode=off) none
    for name in psm_rows:
        assert after[name][0] == "-" and after[name][1] != "-", (name, after[name])
    for label, (a, b) in seen["error_cells"].items():
        assert seen["error_cells_after_swap"][label] == [b, a]
    assert any(s.startswith("errors of the frame at") for s in seen["texts_after_swap"])


# -- item 8 -------------------------------------------------------------------------------------
def test_the_panel_leaves_the_image_its_room_and_resizes_and_folds(panel):
    seen, out = panel
    first = seen["first"]
    ww, wh = first["window"]
    px, py, pw, ph = first["panel"]
    assert pw <= ww / 3 + 1 and ph <= wh  # 44% of a 960 window before issue 35
    x, y, w, h = _viewport(first)
    assert x >= px + pw - 1 and x + w == ww and h == wh  # the image beside the panel, not under it
    # The right edge dragged 80 px left: the panel narrows, the image widens, the camera stays.
    r = seen["resized"]
    assert r["panel"][2] == pytest.approx(pw - 80, abs=2)
    assert _viewport(r)[2] == pytest.approx(w + 80, abs=2) and r["render_size"][0] == _viewport(r)[2]
    assert r["camera"] == seen["camera_before_resize"]
    # Folded with its arrow: a title bar, and the image takes the whole window.
    f = seen["folded"]
    assert f["collapsed"] and f["panel"][3] < 40
    assert _viewport(f) == (0, 0, ww, wh) and f["camera"] == r["camera"]
    opened, folded = (load(out / f"panel_{ww}x{wh}{tag}.png")[60:wh - 40, 20:int(px + pw) - 20] for tag in ("", "_folded"))
    assert dark_grey(opened) > 0.5 and dark_grey(folded) < 0.1  # where the panel was, the scene


def test_the_panel_s_sections_are_indented_under_their_headers(panel):
    seen, _ = panel
    x = seen["indent"]
    assert x["Render"] >= x["Settings"] + 6  # Settings > Render
    assert x["time each pass alone"] >= x["GPU timings"] + 6


def test_the_panel_scrolls_under_the_wheel_without_moving_the_camera(panel):
    seen, _ = panel
    scroll, scroll_max = seen["panel_scroll"]
    assert scroll_max > 0 and scroll > 0  # the panel is taller than the window and scrolled
    assert seen["after_wheel"]["camera"] == seen["first"]["camera"]
    # Over the image the wheel still zooms (a notch towards the target).
    assert seen["after_image_wheel"]["camera"][3] < seen["first"]["camera"][3]


# -- item 9 -------------------------------------------------------------------------------------
def test_a_long_tooltip_wraps_inside_the_window(panel):
    seen, _ = panel
    tip = seen["tooltip"]
    ww, wh = seen["first"]["window"]
    assert tip["doc_len"] > 200 and len(tip["windows"]) == 1, tip
    x, y, w, h = next(iter(tip["windows"].values()))
    assert 0 <= x and x + w <= ww and 0 <= y and y + h <= wh
    assert w <= tip["wrap_px"] + 40 and h > 5 * 13  # broken into lines


def test_the_gpu_graph_legend_lists_every_pass_below_the_plot(panel):
    seen, _ = panel
    plot = dict((t, r) for t, r in seen["plots"])["GPU ms per frame (stacked)"]
    px, _, pw, _ = seen["first"]["panel"]
    below = {name for name, rect in seen["legend"] if rect[1] >= plot[3] and rect[2] <= px + pw}
    assert set(seen["timing_rows"]) <= below and "total (line)" in below


def test_the_sampling_grid_shows_hit_rates_from_the_shipped_fit(views):
    seen, _ = views
    texts = seen["grid_texts"]
    head = [s for s in texts if s.startswith("texture-cache hit rate (modeled")]
    assert head and "NVIDIA H200" in head[0] and "shipped" in head[0] and "2026-12-25" in head[0]
    rates = [s for s in texts if s.endswith("%") and s[:-1].replace(".", "").isdigit()]
    assert len(rates) == 6 and all(0.0 <= float(r[:-1]) <= 100.0 for r in rates)


# -- item 10 ------------------------------------------------------------------------------------
SSAO_P99_DROP_MIN = 18.0  # 8-bit luminance: the darkest 1% of what SSAO takes off the final image
SSAO_DITHER_MAX = 0.12  # of that darkening, the share left in a 4x4 pattern (what a 4x4 box filter removes)


def _ssao_drop(seen, out):
    x, y, w, h = _viewport(seen["layout"])
    on, off = (load(out / f"ssao_{k}.png")[y:y + h, x:x + w].astype(float).mean(axis=2) for k in ("on", "off"))
    drop = off - on
    pad = np.pad(drop, 2, mode="edge")
    box = sum(pad[i:i + h, j:j + w] for i in range(4) for j in range(4)) / 16.0
    dark = drop > 2.0
    return float(np.percentile(drop, 99)), float(np.abs(drop - box)[dark].mean() / drop[dark].mean())


def test_the_default_ssao_darkens_contacts_visibly_without_a_4x4_dither(ssao):
    """The panel's SSAO 'enabled' box unticked: the final image's difference is the AO's darkening.
    The defaults chosen for issue 35 (radius 96 px, intensity 3, blur on) pass; the defaults before
    it (128 px, 1, no blur: the 'ssao_before_35' run) are held to fail the same checks."""
    name, (seen, out) = ssao
    assert seen["enabled_after"] is False  # the click took
    p99, dither = _ssao_drop(seen, out)
    if name == "ssao":
        assert seen["ssao"] == {"ssao.radius_px": 96.0, "ssao.intensity": 3.0, "ssao.blur": True}
        assert p99 >= SSAO_P99_DROP_MIN and dither <= SSAO_DITHER_MAX, (p99, dither)
    else:
        assert p99 < SSAO_P99_DROP_MIN and dither > SSAO_DITHER_MAX, (p99, dither)
