"""The real window under Xvfb: `python -m app --frames N --screenshot F` opens it, draws the panel
over the scene, saves the window's pixels and exits 0; one run per debug view.

Needs a display: $DISPLAY if set, else an Xvfb server this module starts (`apt-get install -y
xvfb xauth`; .ci/run installs it). Skipped, with that reason, only when there is neither.
"""
from __future__ import annotations

import ctypes.util
import json
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from app import ROOT
from app.ui.debug_views import VIEW_NAMES

pytestmark = pytest.mark.window

W, H = 512, 320
# Small and fast on llvmpipe; animation off so the window and a headless render see one time.
SETTINGS = ["render.animate=false", "render.shadow_map_size=512", "psm.resolution=64", "psm.depth=64",
            "particles.count=2048", "ssao.samples=8"]
FRAMES = 3
# Per-view extras: 4x4 interleaving with the baseline's jitter tile only moves samples by the
# snapping (at most 2 px), so on this mostly unoccluded scene the difference view would be as
# near-white as the AO view; 2x2 (tile 2 against the baseline's 4) and a strong AO make it show.
VIEW_SETTINGS = {"ssao.diff": ["--set", "ssao.interleave=2", "--set", "ssao.intensity=4"],
                 "particles.diff": ["--set", "particles.resolution=half", "--set", "particles.edge_refine=false"]}


@pytest.fixture(scope="module")
def display():
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no DISPLAY and no Xvfb: install it with `apt-get install -y xvfb xauth` to run the window tests")
    read_fd, write_fd = os.pipe()
    # -displayfd: Xvfb picks a free display number and writes it when it is ready to accept clients.
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    with os.fdopen(read_fd) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.fail("Xvfb did not start")
    try:
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def run_app(display, out: Path, *args, frames=FRAMES, env_extra=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env_extra or {})}
    if display is None:  # --window headless: no X server at all
        env.pop("DISPLAY", None)
    else:
        env["DISPLAY"] = display
    cmd = [sys.executable, "-m", "app", "--frames", str(frames), "--screenshot", str(out), "--size", f"{W}x{H}"]
    for s in SETTINGS:
        cmd += ["--set", s]
    proc = subprocess.run([*cmd, *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    return proc


def load(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(np.int16)


def panel_columns() -> int:
    """Right edge of the panel, as the window lays it out (it sits at the left)."""
    from app.ui.layout import PANEL_MARGIN_PX, panel_width_px

    return PANEL_MARGIN_PX + panel_width_px(W)


def dark_grey(area) -> float:
    """Fraction of pixels in ImGui's dark grey window colour (equal channels, below 70)."""
    return float(((np.abs(area - area.mean(axis=2, keepdims=True)).max(axis=2) < 8) & (area.mean(axis=2) < 70)).mean())


def test_window_shows_panel_over_the_scene(display, tmp_path, ctx, default_scene):
    out = tmp_path / "window.png"
    log_path = tmp_path / "frames.json"
    proc = run_app(display, out, "--frame-log", str(log_path), frames=6)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    check_frame_log(json.loads(log_path.read_text()), frames=6)
    img = load(out)
    assert img.shape == (H, W, 3)
    assert img.std() > 20  # not blank

    # The same frame headless (EGL, no window): the scene right of the panel must match it,
    # and the panel's pixels must not.
    from app.capture import render_headless
    from app.settings import apply_assignments
    from conftest import small_settings

    # The scene fills the viewport right of the panel, rendered at that size (render.size follows it).
    right = panel_columns()
    s = apply_assignments(small_settings(default_scene), [*SETTINGS, f"render.size={W - right}x{H}"])
    renderer, frame = render_headless(ctx, default_scene, s)
    try:
        scene_img = renderer.read_color()[..., :3].astype(np.int16)
    finally:
        renderer.release()
    panel_area = slice(20, right - 20)
    assert dark_grey(img[:, panel_area]) > 0.25 > 0.05 > dark_grey(scene_img)
    diff_view = np.abs(img[:, right + 8:] - scene_img[:, 8:]).mean()
    assert diff_view < 4.0, f"the scene beside the panel differs from the headless render by {diff_view:.1f}"
    # Beside it, the panel over the window's background: nothing of the scene under it.
    assert np.abs(img[:, 10:right - 10].mean(axis=(0, 1)) - scene_img.mean(axis=(0, 1))).max() > 25.0
    # The panel has text: bright glyphs on the dark window.
    panel = img[40:H - 20, 10:right - 10].mean(axis=2)
    assert (panel > 180).mean() > 0.005


@pytest.mark.skipif(ctypes.util.find_library("GLX_mesa") is None, reason="no Mesa GLX vendor library to force")
def test_the_window_opens_with_the_glx_vendor_forced(display, tmp_path):
    """As the GPU machine forces NVIDIA's (``__GLX_VENDOR_LIBRARY_NAME=nvidia``): with a vendor
    forced, the copy of libglvnd that imgui_bundle's wheel carries must not be the first loaded,
    or the window's GLX finds no config (app/window.py load_system_glx)."""
    out = tmp_path / "forced.png"
    proc = run_app(display, out, frames=2, env_extra={"__GLX_VENDOR_LIBRARY_NAME": "mesa"})
    assert proc.returncode == 0, proc.stderr
    assert load(out).std() > 20


def test_headless_window_draws_the_x_window_s_frame_without_a_display(display, tmp_path):
    """``--window headless`` (offscreen EGL, two frames in flight): the same pixels, UI included,
    as the window under Xvfb, and the same frame log, with no DISPLAY."""
    x_png, h_png = tmp_path / "x.png", tmp_path / "h.png"
    x = run_app(display, x_png, frames=6)
    h = run_app(None, h_png, "--window", "headless", "--frame-log", str(tmp_path / "h.json"), frames=6)
    assert x.returncode == 0 and h.returncode == 0, (x.stderr, h.stderr)
    assert "Traceback" not in h.stderr
    log = json.loads((tmp_path / "h.json").read_text())
    check_frame_log(log, frames=6)
    assert log["window_backend"] == "headless"
    a, b = load(x_png), load(h_png)
    assert a.shape == b.shape == (H, W, 3)
    diff = np.abs(a - b)
    assert diff.mean() < 1.0 and (diff.max(axis=2) > 8).mean() < 0.01, (diff.mean(), (diff.max(axis=2) > 8).mean())
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["PYTHONPATH"] = str(ROOT)
    proc = subprocess.run([sys.executable, "-m", "app", "--window", "headless"], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--window headless needs --frames" in proc.stderr and "Traceback" not in proc.stderr


def test_swap_throttle_waits_for_the_frame_depth_frames_back(ctx):
    from app.window import SwapThrottle

    t = SwapThrottle(ctx, depth=2)
    try:
        for frame in range(5):
            t.end_frame()
            assert t.waits == max(0, frame + 1 - 2)
        assert ctx.error == "GL_NO_ERROR"
    finally:
        t.release()


def check_frame_log(log: dict, frames: int):
    """The frame log of a scripted run: one interval per presented frame after the first, the
    statistics recomputed here from the intervals it kept."""
    intervals = np.asarray(log["frame_ms"], np.float64)
    assert log["frames"] == frames and intervals.shape == (frames - 1,)
    assert np.all(np.isfinite(intervals)) and np.all(intervals > 0)
    kept = intervals[log["warmup_frames"]:]
    assert 0 <= log["warmup_frames"] <= frames // 4 and kept.size >= 1
    assert log["frame_ms_stats"]["median_ms"] == pytest.approx(float(np.median(kept)))
    assert log["fps_mean"] == pytest.approx(kept.size / (kept.sum() / 1e3))
    # render.size follows the viewport: the window right of the panel (issue 35).
    assert log["window_size"] == [W, H] and log["render_size"] == [W - panel_columns(), H]
    assert log["device"] and log["particles"] > 0
    assert {"simulate", "composite", "ui"} <= set(log["gpu_ms"]), sorted(log["gpu_ms"])


def test_a_scripted_run_ends_with_what_the_gpu_refused(tmp_path):
    """--frames N has no one to read the panel: a refused compare B, or A's own settings that the
    GPU cannot hold (a 2 GiB PSM accumulator, over llvmpipe's 1 GiB a texture), exit 2 with the
    message and save no screenshot."""
    big = ["psm.resolution=1024", "psm.depth=512"]
    compute = ["--set", "psm.voxelize=compute"]  # the accumulator's path, whatever auto takes on this GPU
    cases = {"compare": ([*compute, *(a for s in big for a in ("--compare-set", s))], "B does not fit the memory budget"),
             "a": ([*compute, *(a for s in [*big, "psm.memory_budget_mb=65536"] for a in ("--set", s))],
                   "psm.resolution=1024, psm.depth=512: pass 'psm' could not make its GPU objects")}
    for name, (args, message) in cases.items():
        out = tmp_path / f"{name}.png"
        proc = run_app(None, out, "--window", "headless", *args, frames=2)
        assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, (name, proc.stderr)
        assert not out.exists()


def test_refusals_before_the_window_opens(display, tmp_path):
    proc = run_app(display, tmp_path / "x.png", "--debug-view", "no_such_view")
    assert proc.returncode == 2 and "no_such_view" in proc.stderr and "shadow_map" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "app", "--frame-log", str(tmp_path / "f.json")], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--frame-log needs --frames" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "f.json").exists()


def test_every_debug_view_is_drawn_and_distinct(display, tmp_path):
    outs = {name: tmp_path / f"{name}.png" for name in VIEW_NAMES}
    with ThreadPoolExecutor(max_workers=2) as pool:  # llvmpipe runs each on its own threads too
        procs = dict(zip(outs, pool.map(lambda n: run_app(display, outs[n], "--debug-view", n, *VIEW_SETTINGS.get(n, [])), outs)))
    images = {}
    for name, proc in procs.items():
        assert proc.returncode == 0, f"{name}: {proc.stderr}"
        img = load(outs[name])
        right = panel_columns()
        assert dark_grey(img[:, 20:right - 20]) > 0.25, f"{name}: no panel"
        area = img[:, right + 4:]
        assert area.std() > 8.0, f"debug view {name} is blank beside the panel"
        images[name] = area
    names = list(images)
    width = min(a.shape[1] for a in images.values())
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            differ = (np.abs(images[a][:, -width:] - images[b][:, -width:]).max(axis=2) > 24).mean()
            assert differ > 0.02, f"debug views {a} and {b} look the same ({differ:.1%} of pixels differ)"


def test_headless_path_imports_no_ui_toolkit(tmp_path):
    code = ("import sys, app.cli, app.capture, app.renderer\n"
            "from app.gpu.context import create_headless_context\n"
            "from app.capture import render_headless\n"
            "from app.scene import load_scene, scene_settings\n"
            "from app import DEFAULT_SCENE\n"
            "sc = load_scene(DEFAULT_SCENE); s = scene_settings(sc)\n"
            "s.update({'render.size': (64, 36), 'psm.resolution': 32, 'psm.depth': 32, 'particles.count': 256,"
            " 'render.shadow_map_size': 512})\n"
            "r, f = render_headless(create_headless_context(), sc, s); r.release()\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('imgui_bundle', 'pyglet', 'moderngl_window', 'glfw')"
            " or m.startswith('app.ui') or m == 'app.window']\n"
            "print('UI MODULES:', bad)\n"
            "assert not bad\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("DISPLAY", None)
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# Drives a real Viewer through moderngl-window's own event handlers (the ones pyglet calls; y up),
# then asks for settings the GPU refuses. Prints what the test checks, as JSON.
_DRIVE = """
import json, sys
import pyglet
from app import DEFAULT_SCENE
from app.scene import load_scene, scene_settings
from app.ui.viewer import Viewer
from app.window import _open_window

W, H = {w}, {h}
sc = load_scene(DEFAULT_SCENE)
s = scene_settings(sc)
s.update({{'render.size': (W, H), 'render.animate': False, 'psm.resolution': 64, 'psm.depth': 64,
          'particles.count': 2048, 'render.shadow_map_size': 512}})
wnd = _open_window((W, H), vsync=False)
v = Viewer(wnd, sc, s, scripted=True)
out = {{}}
try:
    x, y = W - 40, H // 2  # right of the panel, pyglet coordinates (origin bottom-left)
    wnd.on_mouse_motion(x, y, 0, 0)
    v.frame(1 / 60)
    v.frame(1 / 60)
    cam = v.renderer.camera
    out['yaw0'], out['pitch0'] = cam.yaw_deg, cam.pitch_deg
    left = pyglet.window.mouse.LEFT
    wnd.on_mouse_press(x, y, left, 0)
    wnd.on_mouse_drag(x + 20, y - 10, 20, -10, left, 0)  # 20 px right, 10 px down the screen
    wnd.on_mouse_release(x + 20, y - 10, left, 0)
    out['yaw1'], out['pitch1'] = cam.yaw_deg, cam.pitch_deg
    wnd.on_key_press(pyglet.window.key.F1, 0)
    out['panel_after_f1'] = v.layout.show_panel
    wnd.on_key_press(pyglet.window.key.F1, 0)
    good = v.store.live
    refused = good.copy()
    refused.update({{'psm.resolution': 1024, 'psm.depth': 512, 'psm.memory_budget_mb': 1}})
    v.store.change(refused)
    out['drew'] = v.frame(1 / 60)
    out['error'] = v.store.error
    out['resolution_after'] = v.store.live['psm.resolution']
    out['budget_after'] = v.store.live['psm.memory_budget_mb']
    v.frame(1 / 60)
    out['error_next_frame'] = v.store.error
finally:
    v.release()
    wnd.destroy()
print('RESULT ' + json.dumps(out))
"""


def test_viewer_wires_mouse_keys_and_the_settings_rollback(display):
    import json

    from app.ui.camera_input import ORBIT_DEG_PER_PX

    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", _DRIVE.format(w=W, h=H)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT "):])
    assert out["yaw1"] == pytest.approx(out["yaw0"] - 20 * 0.3) and ORBIT_DEG_PER_PX == 0.3
    assert out["pitch1"] == pytest.approx(out["pitch0"] + 10 * 0.3)
    assert out["panel_after_f1"] is False
    # The refused PSM size rolled back to the one that rendered; the frame was still drawn and
    # the message stays for the panel on the next frame.
    assert out["drew"] is True
    assert out["resolution_after"] == 64 and out["budget_after"] != 1
    assert "psm.memory_budget_mb" in out["error"] and "kept the last settings" in out["error"]
    assert out["error_next_frame"] == out["error"]
