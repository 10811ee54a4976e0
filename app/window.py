"""The interactive window: the renderer's image, an orbit camera on the mouse, and the tuning UI.

``run_window`` opens a resizable moderngl-window window (pyglet, OpenGL 4.5 core) that owns an
app.renderer.Renderer. Each frame: render the scene at render.size (the window's size unless
a fixed resolution is picked, then scaled to fit), show it (or a full-window debug view), then
draw the Dear ImGui panel on top. Scripted runs (``frames=N``) render N frames at a fixed
1/60 s step, save the window's pixels (UI included) to ``screenshot`` and return 0.

User errors never end the session: a setting the GPU refuses, a bad preset or a shader that
fails to hot-reload shows its message in the panel and the last good state keeps running.
Only this module and app/ui/* import imgui or a window toolkit.
"""
from __future__ import annotations

import io as _io
import time
from pathlib import Path

import moderngl
import numpy as np

from app import SCREENSHOT_DIR
from app.errors import PsmlabError
from app.fileio import atomic_write_bytes
from app.gpu.state import fullscreen_triangle
from app.gpu.uniforms import write_uniform
from app.scene import load_scene
from app.settings import Settings

# (key, what it does): the panel's help lists exactly these; _on_key handles them.
KEYS = (
    ("F1", "show / hide the panel"),
    ("R", "reset the camera to the scene's"),
    ("P", "screenshot of the window to screenshots/"),
    ("Space", "pause / resume scene time (render.animate)"),
    ("F11", "fullscreen"),
    ("Esc", "quit"),
)
HOT_RELOAD_PERIOD_S = 0.5
SCRIPTED_DT_S = 1.0 / 60.0
ORBIT_DEG_PER_PX = 0.3
ZOOM_PER_NOTCH = 0.9
PANEL_WIDTH_PX = 420
PANEL_MARGIN_PX = 6
CLICK_SLOP_PX = 4  # a press and release closer than this pick a pixel instead of orbiting


def panel_width_px(window_width: int) -> int:
    """The panel's first width: at most PANEL_WIDTH_PX, leaving over half of a small window to the image."""
    return int(min(PANEL_WIDTH_PX, max(window_width * 0.45, 280)))


def run_window(scene_path, settings: Settings, frames: int | None = None, screenshot=None,
               debug_view: str | None = None, preset: str | None = None) -> int:
    """Open the window; returns the exit code (0). Bad input raises PsmlabError before it opens."""
    from app.ui.debug_views import view_spec

    if debug_view is not None:
        view_spec(debug_view)
    if screenshot is not None and frames is None:
        raise PsmlabError("a window screenshot needs frames=N (how many frames to run before saving)")
    if frames is not None and frames < 1:
        raise PsmlabError(f"frames={frames}: expected a positive number of frames")
    scene = load_scene(scene_path)
    wnd = _open_window(tuple(settings["render.size"]), vsync=frames is None)
    viewer = None
    try:
        viewer = Viewer(wnd, scene, settings, debug_view=debug_view, preset=preset, scripted=frames is not None)
        return viewer.run(frames, screenshot)
    finally:
        if viewer is not None:
            viewer.release()
        wnd.destroy()
        wnd.close()


def _open_window(size, vsync: bool):
    try:
        import moderngl_window
        from moderngl_window.context.pyglet import Window

        wnd = Window(title="psmlab", gl_version=(4, 5), size=size, resizable=True, vsync=vsync, samples=0)
    except Exception as exc:  # pyglet raises its own (display, config) exceptions; all mean "no window"
        raise PsmlabError(f"cannot open an OpenGL 4.5 window ({type(exc).__name__}: {exc}); without a display, "
                          "use `psmlab capture` (headless) or run under xvfb-run") from None
    moderngl_window.activate_context(window=wnd)
    return wnd


class Viewer:
    def __init__(self, wnd, scene, settings: Settings, debug_view=None, preset=None, scripted=False):
        from imgui_bundle import imgui, implot

        from app.gpu.context import check_capabilities
        from app.renderer import OrbitCamera, Renderer
        from app.ui.debug_views import VIEWS, DebugView, view_spec
        from app.ui.imgui_renderer import ImguiRenderer, WindowInput
        from app.ui.panels import DebugViewPanel, PresetsPanel, ScenePanel, SettingsPanel, TimingsPanel

        self.imgui, self.implot, self._orbit_camera = imgui, implot, OrbitCamera
        self.wnd = wnd
        self.ctx: moderngl.Context = wnd.ctx
        check_capabilities(self.ctx)
        self.scene = scene
        self.scripted = scripted
        missing = view_spec(debug_view).missing(settings) if debug_view is not None else {}
        if missing:  # asked for a view: turn on what writes its resource
            settings = settings.copy()
            settings.update(missing, f"debug view {debug_view}")
        self.renderer = Renderer(self.ctx, scene, settings)
        self.good_settings = self.renderer.settings.copy()
        self.scene_time = float(settings["render.time"])
        self.show_panel = True
        self.panel_right_px = 0.0  # right edge of the panel, last frame
        self.want_screenshot = False
        self.messages: list[str] = []  # transient errors and notices, newest last
        self.render_error: str | None = None
        self._last_reload = time.perf_counter()
        self._drag = None  # "scene" while a drag that started outside the UI is on
        self._press_at = None  # where a press outside the UI began (a click picks a pixel)
        self.shown_rect = (0.0, 0.0, 1.0, 1.0)  # the full-window image, UI coordinates (x, y, w, h)

        imgui.create_context()
        implot.create_context()
        imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
        self.ui = ImguiRenderer(self.ctx, self.renderer.shaders)
        self.input = WindowInput(wnd)
        self.input.resize(*wnd.size)
        self.views = {spec.name: DebugView(self.ctx, self.renderer.shaders, spec) for spec in VIEWS}
        self.settings_panel = SettingsPanel()
        self.timings_panel = TimingsPanel()
        self.presets_panel = PresetsPanel(current=preset)
        self.scene_panel = ScenePanel()
        self.views_panel = DebugViewPanel(self.views, debug_view)
        self.blit = self.renderer.shaders.program("common/fullscreen.vert", "ui/blit.frag")
        self._blit_vao = None
        self._blit_gen = None
        self._hook_events()
        if missing:
            self._notice("for this view: " + ", ".join(f"{k} = {v}" for k, v in missing.items()))

    # -- events -----------------------------------------------------------------------------------
    def _hook_events(self):
        w = self.wnd
        w.exit_key = None  # Esc is ours: it must not quit while ImGui has a text field focused
        w.resize_func = self.input.resize
        w.key_event_func = self._on_key
        w.unicode_char_entered_func = self.input.text
        w.mouse_position_event_func = lambda x, y, dx, dy: self.input.mouse_position(x, y)
        w.mouse_press_event_func = self._on_press
        w.mouse_release_event_func = self._on_release
        w.mouse_drag_event_func = self._on_drag
        w.mouse_scroll_event_func = self._on_scroll

    def _on_key(self, key, action, modifiers):
        if self.input.key(key, action, modifiers) or action != self.wnd.keys.ACTION_PRESS:
            return
        k = self.wnd.keys
        if key == k.F1:
            self.show_panel = not self.show_panel
        elif key == k.R:
            self.renderer.camera = self._orbit_camera.from_scene(self.scene)
        elif key == k.P:
            self.want_screenshot = True
        elif key == k.SPACE:
            s = self.renderer.settings.copy()
            s.set("render.animate", not s["render.animate"])
            self.renderer.settings = s
        elif key == k.ESCAPE:
            self.wnd.close()

    def _on_press(self, x, y, button):
        captured = self.input.mouse_button(x, y, button, True)
        self._drag = None if captured else "scene"
        self._press_at = (x, y) if not captured and button == self.wnd.mouse.left else None

    def _on_release(self, x, y, button):
        self.input.mouse_button(x, y, button, False)
        press = self._press_at
        if press is not None and button == self.wnd.mouse.left and np.hypot(x - press[0], y - press[1]) < CLICK_SLOP_PX:
            self._pick((x, y), self.shown_rect)
        self._press_at = None
        if not any((self.wnd.mouse_states.left, self.wnd.mouse_states.right, self.wnd.mouse_states.middle)):
            self._drag = None

    def _on_drag(self, x, y, dx, dy):
        self.input.mouse_position(x, y)
        if self._drag != "scene":
            return
        cam = self.renderer.camera
        if self.wnd.mouse_states.left:
            cam.yaw_deg -= dx * ORBIT_DEG_PER_PX
            cam.pitch_deg = float(np.clip(cam.pitch_deg + dy * ORBIT_DEG_PER_PX, -89.0, 89.0))
        elif self.wnd.mouse_states.right:
            view = cam.state(self.renderer.settings["render.size"]).view
            right, up = view[:3, 0].astype(np.float64), view[:3, 1].astype(np.float64)
            px_world = cam.distance * 2.0 * np.tan(np.radians(cam.fov_y_deg) / 2) / max(self.wnd.height, 1)
            cam.target = cam.target - right * dx * px_world + up * dy * px_world

    def _pick(self, pos, rect):
        """A click on an image of the whole frame picks the sampling grid's pixel (when that view is on)."""
        from app.ui.sampling_grid import screen_to_texel

        view = self.views.get(self.views_panel.active)
        if view is not None and view.overlay is not None:
            view.overlay.pick(screen_to_texel(pos, tuple(self.renderer.settings["render.size"]), rect))

    def _on_scroll(self, dx, dy):
        if self.input.scroll(dx, dy):
            return
        cam = self.renderer.camera
        cam.distance = float(np.clip(cam.distance * ZOOM_PER_NOTCH ** dy, cam.near * 4, cam.far * 0.5))

    # -- the loop ---------------------------------------------------------------------------------
    def run(self, frames: int | None, screenshot) -> int:
        last = time.perf_counter()
        n = 0
        while not self.wnd.is_closing:
            now = time.perf_counter()
            dt = SCRIPTED_DT_S if self.scripted else min(now - last, 0.25)
            last = now
            n += 1
            final = frames is not None and n >= frames
            drew = self.frame(dt)
            if final:
                if screenshot is not None:
                    if not drew:
                        raise PsmlabError("the window has no area (minimized?): nothing to save")
                    self._save_window(Path(screenshot))
                return 0
            self.wnd.swap_buffers()
            if not drew:
                time.sleep(0.05)  # minimized: wait for a size instead of spinning
        return 0

    def frame(self, dt: float) -> bool:
        """One frame; False when the window has no area (minimized), then nothing is drawn."""
        bw, bh = self.wnd.buffer_size
        if bw < 1 or bh < 1:
            return False
        self._hot_reload()
        self._track_window_size((bw, bh))
        frame = self._render_scene(dt)
        screen = self.wnd.fbo
        screen.use()
        self.ctx.viewport = (0, 0, bw, bh)
        screen.clear(0.07, 0.07, 0.08, 1.0)
        timers = self.renderer.timers
        view = self.views.get(self.views_panel.active)
        with timers.scope("present"):
            view_image = view.render(frame) if view is not None else None
            if view_image is not None and self.views_panel.full_window:
                shown = self._blit_fit(view_image, self._free_area((bw, bh)), screen)
            else:
                shown = self._blit_fit(frame["color"], (0, 0, bw, bh), screen)
        self.shown_rect = self._ui_rect(shown)
        self.timings_panel.record(self.renderer.timings(), timers.cpu_ms[-1] if timers.cpu_ms else None)
        with timers.scope("ui"):
            self._draw_ui(dt, view, view_image)
            self.ui.render(self.imgui.get_draw_data(), screen)
        if self.want_screenshot:
            self.want_screenshot = False
            try:
                path = self._save_window(SCREENSHOT_DIR / time.strftime("psmlab-%Y%m%d-%H%M%S.png"))
                self._notice(f"screenshot saved: {path}")
            except PsmlabError as exc:
                self._notice(str(exc))
        return True

    def _track_window_size(self, size):
        if self.settings_panel.size_picker.follow_window and tuple(self.renderer.settings["render.size"]) != size:
            s = self.renderer.settings.copy()
            s.set("render.size", size)
            self.renderer.settings = s

    def _render_scene(self, dt):
        s = self.renderer.settings
        if s["render.animate"]:
            self.scene_time += dt
            s = s.copy()
            s.set("render.time", min(self.scene_time, 1e6))
            self.renderer.settings = s
        else:
            self.scene_time = float(s["render.time"])
        try:
            frame = self.renderer.render()
            self.good_settings = self.renderer.settings
            self.render_error = None
            return frame
        except PsmlabError as exc:
            # The GPU refused these settings (e.g. a PSM over the memory budget): back to the last good ones.
            self.render_error = f"{exc} (kept the last settings that rendered)"
            self.renderer.settings = self.good_settings.copy()
            return self.renderer.render()

    def _hot_reload(self):
        now = time.perf_counter()
        if now - self._last_reload < HOT_RELOAD_PERIOD_S:
            return
        self._last_reload = now
        rebuilt = self.renderer.shaders.reload_changed()
        ok = [h for h in rebuilt if h.error is None]
        if ok:
            self._notice(f"reloaded {len(ok)} shader program(s)")

    def _notice(self, text: str):
        self.messages = (self.messages + [text])[-4:]

    def _free_area(self, buffer_size):
        """(x, y, w, h) in pixels right of the panel, where a full-window debug view is not hidden."""
        bw, bh = buffer_size
        x = int(self.panel_right_px) if self.show_panel else 0
        return (x, 0, bw - x, bh) if bw - x >= bw * 0.3 else (0, 0, bw, bh)

    def _blit_fit(self, image, area, screen):
        """Scale ``image`` to fit ``area`` (x, y, w, h), keeping its aspect (1:1 when render.size follows the window)."""
        if self._blit_gen != self.blit.generation:
            if self._blit_vao is not None:
                self._blit_vao.release()
            self._blit_vao = fullscreen_triangle(self.ctx, self.blit.program)
            self._blit_gen = self.blit.generation
        ax, ay, aw, ah = area
        iw, ih = image.size
        scale = min(aw / iw, ah / ih)
        w, h = max(1, int(iw * scale)), max(1, int(ih * scale))
        screen.use()
        self.ctx.viewport = (ax + (aw - w) // 2, ay + (ah - h) // 2, w, h)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        image.use(0)
        write_uniform(self.blit.program, "u_image", 0)
        self._blit_vao.render(vertices=3)
        shown = self.ctx.viewport
        self.ctx.viewport = (0, 0, *screen.size)
        return shown

    def _ui_rect(self, viewport):
        """A GL viewport (framebuffer pixels, origin bottom-left) in UI coordinates (origin top-left)."""
        x, y, w, h = viewport
        bw, bh = self.wnd.buffer_size
        sx, sy = self.wnd.size[0] / max(bw, 1), self.wnd.size[1] / max(bh, 1)
        return (x * sx, (bh - y - h) * sy, w * sx, h * sy)

    def _save_window(self, path: Path) -> Path:
        from PIL import Image

        bw, bh = self.wnd.buffer_size
        pixels = np.frombuffer(self.wnd.fbo.read(viewport=(0, 0, bw, bh), components=3), np.uint8)
        img = Image.fromarray(pixels.reshape(bh, bw, 3)[::-1])
        buf = _io.BytesIO()
        img.save(buf, format="PNG")
        return atomic_write_bytes(path, buf.getvalue())

    # -- the UI -----------------------------------------------------------------------------------
    def switch_scene(self, scene):
        """A new scene, live: its [settings] table over the current settings, its camera."""
        settings = self.renderer.settings.copy()
        settings.update(scene.settings)
        self.scene = scene
        self.renderer.set_scene(scene)
        self.renderer.settings = settings
        self.renderer.camera = self._orbit_camera.from_scene(scene)
        self.messages.append(f"opened {scene.path}")

    def _draw_ui(self, dt, view, view_image):
        imgui = self.imgui
        io = imgui.get_io()
        io.delta_time = max(dt, 1e-4)
        imgui.new_frame()
        if self.show_panel:
            self._draw_panel()
        if view is not None:
            self._draw_view_window(view, view_image)
        imgui.render()

    def _draw_panel(self):
        from app.ui.panels import draw_errors, draw_help

        imgui = self.imgui
        w, h = self.wnd.size
        imgui.set_next_window_pos(imgui.ImVec2(PANEL_MARGIN_PX, PANEL_MARGIN_PX), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size(imgui.ImVec2(panel_width_px(w), h - 12), imgui.Cond_.first_use_ever)
        imgui.begin("psmlab")
        scale_x = self.wnd.buffer_size[0] / max(w, 1)
        self.panel_right_px = (imgui.get_window_pos().x + imgui.get_window_size().x) * scale_x
        size = self.renderer.settings["render.size"]
        imgui.text(f"{Path(self.scene.path).name}  |  render {size[0]}x{size[1]}  |  t = {self.scene_time:.2f} s")
        if imgui.button("screenshot (P)"):
            self.want_screenshot = True
        imgui.same_line()
        if imgui.button("reset camera (R)"):
            self.renderer.camera = self._orbit_camera.from_scene(self.scene)
        errors = [e for e in (self.render_error, *self.renderer.shaders.errors()) if e]
        draw_errors(errors)
        for m in self.messages:
            imgui.text_disabled(m)
        s = self.renderer.settings
        if imgui.collapsing_header("Settings", imgui.TreeNodeFlags_.default_open):
            new = self.settings_panel.draw(s, self.scene, self.wnd.buffer_size)
            if new is not None:
                self.renderer.settings = new
        if imgui.collapsing_header("GPU timings", imgui.TreeNodeFlags_.default_open):
            self.timings_panel.draw(self.renderer.timings())
        if imgui.collapsing_header("Scene"):
            scene = self.scene_panel.draw(self.scene)
            if scene is not None:
                self.switch_scene(scene)
        if imgui.collapsing_header("Presets"):
            new = self.presets_panel.draw(self.renderer.settings, self.scene,
                                          keep_size=self.settings_panel.size_picker.follow_window)
            if new is not None:
                self.renderer.settings = new
        if imgui.collapsing_header("Debug view", imgui.TreeNodeFlags_.default_open if self.views_panel.active else 0):
            new = self.views_panel.draw(self.ui, self.renderer.settings)
            if new is not None:
                self.renderer.settings = new
        if imgui.collapsing_header("Help (keys)"):
            draw_help(KEYS)
        imgui.end()

    def _draw_view_window(self, view, view_image):
        imgui = self.imgui
        w, h = self.wnd.size
        if view_image is None:
            # Say so where the view would be, not only in the panel.
            imgui.set_next_window_pos(imgui.ImVec2(w * 0.5, h * 0.5), imgui.Cond_.always, imgui.ImVec2(0.0, 0.5))
            imgui.set_next_window_size(imgui.ImVec2(min(w * 0.45, 480), 0), imgui.Cond_.always)
            imgui.begin(f"debug view: {view.spec.name}", None, imgui.WindowFlags_.no_collapse)
            imgui.text_wrapped(view.status)
            imgui.end()
            return
        overlay = view.overlay
        if self.views_panel.full_window:
            if overlay is not None:
                # Under every ImGui window, over the image blitted right of the panel.
                overlay.draw(imgui.get_background_draw_list(), self.shown_rect)
                imgui.set_next_window_pos(imgui.ImVec2(w - 8, h - 8), imgui.Cond_.first_use_ever, imgui.ImVec2(1.0, 1.0))
                imgui.set_next_window_bg_alpha(0.8)
                imgui.begin(f"debug view: {view.spec.name}", None, imgui.WindowFlags_.always_auto_resize)
                overlay.draw_info()
                imgui.end()
            return
        side = w * 0.34
        iw, ih = view_image.size
        shown = (side, side * ih / iw)
        imgui.set_next_window_pos(imgui.ImVec2(w - 8, 8), imgui.Cond_.first_use_ever, imgui.ImVec2(1.0, 0.0))
        imgui.begin(f"debug view: {view.spec.name}", None, imgui.WindowFlags_.always_auto_resize)
        self.ui.image(view_image, shown)
        if overlay is not None:
            lo = imgui.get_item_rect_min()
            rect = (lo.x, lo.y, shown[0], shown[1])
            overlay.draw(imgui.get_window_draw_list(), rect)
            if imgui.is_item_clicked():
                pos = imgui.get_mouse_pos()
                self._pick((pos.x, pos.y), rect)
            overlay.draw_info()
        imgui.end()

    def release(self):
        for v in self.views.values():
            v.release()
        if self._blit_vao is not None:
            self._blit_vao.release()
        self.ui.release()
        self.renderer.release()
        self.implot.destroy_context()
        self.imgui.destroy_context()
