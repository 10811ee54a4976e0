"""Issue 35's window sessions, for tests/ui/test_artist_window.py: ``python -m
tests.ui.artist_session SCENARIO OUT_DIR`` with a display. Each opens the real Viewer as
``psmlab`` does (app/window.py: the settings, the debug view, compare's B given at start), then
only sends events (tests/ui/window_driver.py) and runs frames, and writes what was drawn (texts,
item and window rectangles, screenshots) to OUT_DIR/SCENARIO.json and PNGs for the test to check.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from imgui_bundle import imgui

from app import DEFAULT_SCENE
from app.scene import load_scene
from app.settings import SCHEMA, layered_settings
from app.profile import PATH_KEY_BY_NAME
from app.ui.fit import tooltip_wrap_px
from tests.ui.window_driver import Driver

FAST = ["render.shadow_map_size=512", "psm.resolution=64", "psm.depth=64", "particles.count=2048", "ssao.samples=8"]
MAX_ERROR_FRAMES = 30


def open_viewer(size, assignments, debug_view=None, compare_b=None):
    """(viewer, window) as ``psmlab --size WxH --set ... [--debug-view V] [--compare-set ...]`` opens them."""
    from app.ui.viewer import Viewer
    from app.window import _open_window

    scene = load_scene(DEFAULT_SCENE)
    settings = layered_settings(scene.settings, assignments=assignments, size=f"{size[0]}x{size[1]}")
    wnd = _open_window(tuple(size), vsync=False)
    viewer = Viewer(wnd, scene, settings, debug_view=debug_view, scripted=True)
    if compare_b is not None:
        b = layered_settings(settings.as_dict(), assignments=compare_b)
        viewer.start_compare(b, None)
    return viewer, wnd


def close(viewer, wnd):
    viewer.release()
    wnd.destroy()


def camera_of(viewer) -> list:
    c = viewer.renderer.camera
    return [*map(float, c.target), float(c.distance), float(c.yaw_deg), float(c.pitch_deg)]


def layout_of(d: Driver) -> dict:
    v = d.viewer
    return {"panel": d.windows.get("psmlab"), "shown": list(v.shown_rect), "render_size": list(v.store.live["render.size"]),
            "window": list(d.wnd.size), "camera": camera_of(v), "collapsed": v.layout.panel_collapsed}


def compare(out: Path) -> dict:
    """Items 1, 2, 3, 5: `psmlab --compare-set psm.mode=off` while the scene animates (the default)."""
    seen = {}
    viewer, wnd = open_viewer((640, 360), FAST, compare_b=["psm.mode=off"])
    d = Driver(setattr, viewer, wnd)
    try:
        d.move(620, 180)
        d.frame(3)
        seen["start"] = layout_of(d)
        seen["start_texts"] = d.texts("psmlab")
        slider = d.find("slider_float", "divider")
        seen["divider_slider"] = [slider.label, slider.args[4]]
        (out / "compare_split.png").write_bytes(viewer.save_window(out / "compare_split.png").read_bytes())
        # Item 1: ask for the errors while animating; the panel's header says the time of the frame asked for.
        header = d.find("text_wrapped", "default.toml").label
        button = d.reveal("button", "compute errors")
        seen["camera_after_panel_wheel"] = camera_of(viewer)
        d.move(*button.centre)
        d.frame()
        d.press()
        d.frame()
        seen["asked_header"] = d.find("text_wrapped", "default.toml").label  # the frame whose click it was
        d.release()
        frames = 0
        while frames < MAX_ERROR_FRAMES and not any(t.startswith("errors of") for t in d.texts("psmlab")):
            d.frame()
            frames += 1
        seen["header_before"] = header
        seen["error_frames"] = frames
        seen["errors_texts"] = d.texts("psmlab")
        seen["errors_header"] = d.find("text_wrapped", "default.toml").label
        seen["error_cells"] = {label: d.after(label, 2) for label in ("PSM RMSE, receivers", "PSM RMSE, cloud", "AO mean |err|")}
        state = viewer.compare.errors_state
        seen["frozen_time"] = state.time if state is not None else None
        # An independent recomputation of A's PSM error at the time the panel showed at the click.
        from app.compare import psm_error

        t_click = float(seen["asked_header"].split("t = ")[1].split(" s")[0])
        a_at = viewer.store.live.copy()
        a_at.set("psm.mode", "psm")
        a_at.update({"render.time": state.time})
        seen["psm_error_at_frozen_time"] = psm_error(wnd.ctx, viewer.scene, a_at)["receivers_rmse"] if state else None
        seen["t_click"] = t_click
        # Item 5: X swaps; every number follows its side.
        seen["timings_before"] = timing_rows(d)
        d.key("X")
        d.frame()
        seen["timings_after"] = timing_rows(d)
        seen["error_cells_after_swap"] = {label: d.after(label, 2) for label in seen["error_cells"]}
        seen["texts_after_swap"] = d.texts("psmlab")
        d.key("X")  # back
        d.frame()
        # Item 2: Space pauses both sides.
        d.key("SPACE")
        d.frame(2)
        seen["paused_texts"] = d.texts("psmlab")
        cmp = viewer.compare.cmp
        seen["paused"] = {"a_animate": viewer.store.live["render.animate"], "b_animate": cmp.b.settings["render.animate"],
                          "a_time": cmp.a.last_frame.time, "b_time": cmp.b.last_frame.time,
                          "clock": viewer.clock.t}
        d.frame(2)
        seen["paused_later"] = {"a_time": cmp.a.last_frame.time, "b_time": cmp.b.last_frame.time}
        # Item 3: the divider's label shows its value; the flicker and diff views name what they show.
        d.click_item("radio_button", "diff")
        d.frame()
        viewer.save_window(out / "compare_diff.png")
        seen["diff"] = layout_of(d)
    finally:
        close(viewer, wnd)
    return seen


def timing_rows(d: Driver) -> dict:
    """{pass: [A cell, B cell]} of the compare section's timing table, as drawn: the texts between
    the memory line and the errors' button (or progress bar)."""
    items = [i for i in d.items if i.window == "psmlab"]
    first = next(k for k, i in enumerate(items) if i.label.startswith("particle-shadow memory"))
    last = next(k for k, i in enumerate(items) if k > first and i.kind in ("button", "progress_bar"))
    cells = [i.label for i in items[first + 1:last] if i.kind == "text"]
    return {cells[i]: cells[i + 1:i + 3] for i in range(0, len(cells) - 2, 3)}


def views(out: Path) -> dict:
    """Item 4 (a debug view open, then 'compare: B from A') and item 9's sampling grid."""
    seen = {}
    viewer, wnd = open_viewer((640, 360), FAST + ["render.animate=false"], debug_view="ao")
    d = Driver(setattr, viewer, wnd)
    try:
        d.move(620, 180)
        d.frame(2)
        seen["before"] = layout_of(d)
        d.click_item("collapsing_header", "Compare (A/B)")
        d.click_item("button", "compare: B from A")
        d.frame(2)
        seen["after"] = layout_of(d)
        seen["windows"] = sorted(d.windows)
        seen["window_rects"] = d.windows
        seen["texts"] = d.texts()
        seen["compare_on"] = viewer.compare.on
        viewer.save_window(out / "view_compare.png")
    finally:
        close(viewer, wnd)
    viewer, wnd = open_viewer((640, 360), FAST + ["render.animate=false"], debug_view="sampling_grid")
    d = Driver(setattr, viewer, wnd)
    try:
        d.move(620, 180)
        d.frame(2)
        x, y, w, h = viewer.shown_rect
        d.click((x + w * 0.6, y + h * 0.7))  # a click on the image picks the pixel
        d.frame()
        seen["grid_texts"] = d.texts()
    finally:
        close(viewer, wnd)
    return seen


def panel(out: Path, size) -> dict:
    """Items 8 and 9 at one window size: the panel's first width, its edge dragged, the wheel over
    it, a tooltip, the GPU graph's legend, then folding it."""
    seen = {}
    viewer, wnd = open_viewer(size, FAST + ["render.animate=false"])
    d = Driver(setattr, viewer, wnd)
    tag = f"{size[0]}x{size[1]}"
    try:
        w, h = size
        d.move(w - 20, h / 2)
        d.frame(3)
        seen["first"] = layout_of(d)
        seen["indent"] = {label: d.find(kind, label, "psmlab").rect[0] for kind, label in
                          (("collapsing_header", "Settings"), ("collapsing_header", "Render"),
                           ("collapsing_header", "GPU timings"), ("checkbox", "time each pass alone"))}
        viewer.save_window(out / f"panel_{tag}.png")
        # The wheel, the pointer having just moved onto the panel (no frame between): the panel scrolls.
        px, py, pw, ph = d.windows["psmlab"]
        d.move(px + pw / 2, py + ph / 2)
        d.scroll(-3)
        d.frame(2)
        panel_window = imgui.internal.find_window_by_name("psmlab")
        seen["after_wheel"] = layout_of(d)
        seen["panel_scroll"] = [panel_window.scroll.y, panel_window.scroll_max.y]
        # The wheel over the image still zooms.
        d.move(w - 20, h / 2)
        d.frame()
        d.scroll(1)
        d.frame()
        seen["after_image_wheel"] = layout_of(d)
        # A tooltip of the key with the longest doc (its tree opened with a click), hovered.
        d.move(px + pw / 2, py + 40)
        d.scroll(10)  # back to the top
        d.frame(2)
        # (a path key sits in its own section, "How it is computed": app/profile.py)
        key = max((s for s in SCHEMA if s.group in ("psm", "ssao") and s.key not in PATH_KEY_BY_NAME),
                  key=lambda s: len(s.doc))
        title = {"psm": "PSM", "ssao": "SSAO"}[key.group]
        d.click_item(("tree_node", "collapsing_header"), title, "psmlab")
        d.frame()
        item = next(i for i in d.items if i.label.endswith(f"##{key.key}") and i.window == "psmlab")
        item = d.reveal(item.kind, item.label)
        d.move(item.rect[0] + 20, item.centre[1])
        d.frame(30)  # past Dear ImGui's hover delay
        tips = {k: v for k, v in d.windows.items() if k.startswith("##Tooltip")}
        seen["tooltip"] = {"key": key.key, "doc_len": len(key.doc), "windows": tips, "wrap_px": tooltip_wrap_px()}
        d.move(w - 20, h / 2)  # off the panel: the tooltip goes
        d.frame()
        # The stacked GPU graph's legend, under the plot (scrolled into view).
        d.reveal("color_button", "##total (line)")
        d.frame()
        seen["plots"] = d.plots
        seen["legend"] = [[i.label, list(i.rect)] for i in d.items if i.kind == "text" and i.window == "psmlab"]
        seen["timing_rows"] = [r["pass"] for r in viewer.renderer.timings()]
        # Drag the panel's right edge 80 px to the left: it narrows, the image widens, the camera stays.
        px, py, pw, ph = d.windows["psmlab"]
        camera = camera_of(viewer)
        d.move(px + pw - 1, py + ph * 0.6)
        d.frame()
        d.press()
        d.frame()
        d.drag_to(px + pw - 81, py + ph * 0.6)
        d.frame()
        d.release()
        d.frame(2)
        seen["resized"] = layout_of(d)
        seen["camera_before_resize"] = camera
        # Fold it to its title bar with the arrow: the image takes the window.
        px, py, pw, ph = d.windows["psmlab"]
        arrow = (px + imgui.get_style().frame_padding.x + imgui.get_font_size() / 2, py + imgui.get_frame_height() / 2)
        d.click(arrow)
        d.frame(2)
        seen["folded"] = layout_of(d)
        viewer.save_window(out / f"panel_{tag}_folded.png")
    finally:
        close(viewer, wnd)
    return seen


def ssao(out: Path, extra=()) -> dict:
    """Item 10: the default SSAO in the final image: a screenshot, then SSAO's 'enabled' box
    unticked in the panel (Settings > SSAO), another; the difference is what the AO darkens."""
    viewer, wnd = open_viewer((640, 360), ["render.animate=false", "render.shadow_map_size=512", "psm.resolution=64",
                                           "psm.depth=64", "particles.count=2048", *extra])
    d = Driver(setattr, viewer, wnd)
    seen = {}
    try:
        d.move(620, 180)
        d.frame(3)
        viewer.save_window(out / "ssao_on.png")
        seen["layout"] = layout_of(d)
        d.click_item(("tree_node", "collapsing_header"), "SSAO", "psmlab")
        d.click_item("checkbox", "enabled##ssao.enabled")
        d.move(620, 180)
        d.frame(2)
        seen["enabled_after"] = viewer.store.live["ssao.enabled"]
        viewer.save_window(out / "ssao_off.png")
        seen["ssao"] = {k: viewer.store.live[k] for k in ("ssao.radius_px", "ssao.intensity", "ssao.blur")}
    finally:
        close(viewer, wnd)
    return seen


SCENARIOS = {"compare": compare, "views": views, "ssao": ssao,
             "ssao_before_35": lambda out: ssao(out, ["ssao.radius_px=128", "ssao.intensity=1", "ssao.blur=false"]),
             "panel_1280": lambda out: panel(out, (1280, 720)), "panel_960": lambda out: panel(out, (960, 540))}


if __name__ == "__main__":
    name, out_dir = sys.argv[1], Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    result = SCENARIOS[name](out_dir)
    (out_dir / f"{name}.json").write_text(json.dumps(result, default=str))
