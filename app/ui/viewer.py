"""The interactive session: wires the window's events, the settings store, the renderer, the
panels, hot reload and screenshots.

Each frame: reload changed shaders (every HOT_RELOAD_PERIOD_S), render the scene at render.size
through the SettingsStore (a refused change rolls back), show it (or a full-window debug view, or
compare mode's image) scaled to fit the viewport (the window right of the panel; render.size
follows it unless a size was picked), draw the panel and the debug-view window on top, then
carry out what the user asked for there. Scripted runs step scene time by SCRIPTED_DT_S.
"""
from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
from imgui_bundle import imgui, implot

from app import SCREENSHOT_DIR
from app.errors import PsmlabError
from app.fileio import atomic_write_bytes
from app.gpu.context import check_capabilities
from app.renderer import OrbitCamera, Renderer
from app.ui.blit import Blit
from app.ui.camera_input import CameraInput, key_actions
from app.ui.compare_mode import CompareMode
from app.ui.debug_views import VIEWS, DebugView, view_spec
from app.ui.imgui_renderer import ImguiRenderer, WindowInput
from app.ui.layout import PanelInputs, PanelLayout, ui_rect
from app.ui.sampling_grid import screen_to_texel
from app.ui.settings_store import SceneClock, SettingsStore

HOT_RELOAD_PERIOD_S = 0.5
SCRIPTED_DT_S = 1.0 / 60.0
MAX_DT_S = 0.25  # a stall (a breakpoint, a dragged window) does not jump the animation
MESSAGES_KEPT = 4
BACKGROUND = (0.07, 0.07, 0.08, 1.0)


class Viewer:
    def __init__(self, wnd, scene, settings, debug_view=None, preset=None, scripted=False):
        self.wnd = wnd
        self.ctx = wnd.ctx
        check_capabilities(self.ctx)
        self.scene = scene
        self.scripted = scripted
        self.messages: list[str] = []  # transient notices, newest last
        missing = view_spec(debug_view).missing(settings) if debug_view is not None else {}
        if missing:  # asked for a view: turn on what writes its resource
            settings = settings.copy()
            settings.update(missing, f"debug view {debug_view}")
            self._notice("for this view: " + ", ".join(f"{k} = {v}" for k, v in missing.items()))
        self.renderer = Renderer(self.ctx, scene, settings)
        self.store = SettingsStore(self.renderer.settings)
        self.clock = SceneClock(settings["render.time"])  # the scene time shown: self.clock.t
        self.want_screenshot = False
        self._last_reload = time.perf_counter()
        self.shown_rect = (0.0, 0.0, 1.0, 1.0)  # the full-window image, UI coordinates (x, y, w, h)

        imgui.create_context()
        implot.create_context()
        imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
        self.ui = ImguiRenderer(self.ctx, self.renderer.shaders)
        self.input = WindowInput(wnd)
        self.input.resize(*wnd.size)
        self.camera_input = CameraInput()
        self.views = {spec.name: DebugView(self.ctx, self.renderer.shaders, spec) for spec in VIEWS}
        self.layout = PanelLayout(self.views, debug_view, preset)
        self.blit = Blit(self.ctx, self.renderer.shaders)
        self.compare = CompareMode(self.ctx)  # off until the panel starts it
        self._hook_events()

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
        self._actions = {"toggle_panel": self.layout.toggle_panel, "reset_camera": self.reset_camera,
                         "screenshot": self.request_screenshot, "toggle_animate": self.toggle_animate,
                         "compare_swap": self.compare_swap, "compare_keep": self.compare_keep, "quit": w.close}
        self._key_actions = key_actions(w.keys)
        self._button_names = {w.mouse.left: "left", w.mouse.right: "right", w.mouse.middle: "middle"}

    def _on_key(self, key, action, modifiers):
        if self.input.key(key, action, modifiers) or action != self.wnd.keys.ACTION_PRESS:
            return
        name = self._key_actions.get(key)
        if name is not None:
            self._actions[name]()

    def _on_press(self, x, y, button):
        captured = self.input.mouse_button(x, y, button, True)
        if not captured and button == self.wnd.mouse.left and self.compare.press(x, y, self.shown_rect):
            captured = True  # the split's divider, not the camera
        self.camera_input.press(x, y, self._button_names.get(button), captured)

    def _on_release(self, x, y, button):
        self.input.mouse_button(x, y, button, False)
        self.compare.release()
        states = self.wnd.mouse_states
        click = self.camera_input.release(x, y, self._button_names.get(button),
                                          still_down=any((states.left, states.right, states.middle)))
        if click is not None:
            self._pick(click, self.shown_rect)

    def _on_drag(self, x, y, dx, dy):
        self.input.mouse_position(x, y)
        if self.compare.dragging_divider:
            self.compare.drag(x, self.shown_rect)
            return
        states = self.wnd.mouse_states
        held = "left" if states.left else "right" if states.right else None
        self.camera_input.drag(self.renderer.camera, dx, dy, held, self.store.live["render.size"], self.wnd.height)

    def _on_scroll(self, dx, dy):
        # ImGui's want_capture_mouse is last frame's: a pointer that has just moved onto the panel
        # still reads False, so the panel's own rectangle decides too.
        over_ui = self.layout.over_ui(self.input.pointer)
        if not self.input.scroll(dx, dy) and not over_ui:
            self.camera_input.scroll(self.renderer.camera, dy)

    def _pick(self, pos, rect):
        """A click on an image of the whole frame picks the sampling grid's pixel (when that view
        is on) and the ray plot's (when its section is open)."""
        texel = screen_to_texel(pos, tuple(self.store.live["render.size"]), rect)
        view = self.views.get(self.layout.views_panel.active)
        if view is not None and view.overlay is not None:
            view.overlay.pick(texel)
        if self.layout.ray_panel.open:
            self.layout.ray_panel.pick(texel)

    # -- actions ----------------------------------------------------------------------------------
    def reset_camera(self):
        self.renderer.camera = OrbitCamera.from_scene(self.scene)

    def request_screenshot(self):
        self.want_screenshot = True

    def toggle_animate(self):
        self.store.set("render.animate", not self.store.live["render.animate"])

    def start_compare(self, b_settings, view: str | None = None):
        """Compare mode on with ``b_settings`` as B (refusals show in the panel)."""
        self.compare.start(self.renderer, self.scene, b_settings)
        if view is not None:
            self.compare.mode = view

    def compare_swap(self):
        """Compare mode: A takes B's settings and B A's."""
        if self.compare.on:
            self.store.change(self.compare.swap(self.store.live))
            self.layout.timings_panel.forget()  # the graph's history was the other side's

    def compare_keep(self):
        """Compare mode: copy B into A ("keep this")."""
        if self.compare.on:
            self.store.change(self.compare.keep())

    def switch_scene(self, scene):
        """A new scene, live: its [settings] table over the current settings, its camera."""
        settings = self.store.live.copy()
        settings.update(scene.settings)
        self.scene = scene
        self.renderer.set_scene(scene)
        self.store.change(settings)
        if self.compare.on:
            self.compare.switch_scene(scene)
        self._notice(f"opened {scene.path}")

    def _notice(self, text: str):
        self.messages = (self.messages + [text])[-MESSAGES_KEPT:]

    # -- the loop ---------------------------------------------------------------------------------
    def run(self, frames: int | None, screenshot, frame_log=None) -> int:
        """The event loop; with ``frames`` it stops after that many. ``frame_log`` (a
        app.bench.window_log.FrameLog) gets the time after each frame is presented."""
        last = time.perf_counter()
        n = 0
        while not self.wnd.is_closing:
            now = time.perf_counter()
            dt = SCRIPTED_DT_S if self.scripted else min(now - last, MAX_DT_S)
            last = now
            n += 1
            drew = self.frame(dt)
            cpu_ms = (time.perf_counter() - now) * 1e3
            if self.scripted:
                self._fail_on_refusal()
            if frames is not None and n >= frames:
                if screenshot is not None:
                    if not drew:
                        raise PsmlabError("the window has no area (minimized?): nothing to save")
                    self.save_window(Path(screenshot))
                if frame_log is not None:
                    self.ctx.finish()  # the last frame's GPU work counts in its interval
                    frame_log.presented(cpu_ms=cpu_ms)
                return 0
            self.wnd.swap_buffers()
            if frame_log is not None:
                frame_log.presented(cpu_ms=cpu_ms)
            if not drew:
                time.sleep(0.05)  # minimized: wait for a size instead of spinning
        return 0

    def _fail_on_refusal(self):
        """A scripted run (frames=N) has no one to read the panel: settings it was given that the
        GPU refused (A's, or compare B's) end it with that message, before any screenshot."""
        refused = self.store.error or self.compare.error
        if refused:
            raise PsmlabError(refused)

    def frame(self, dt: float) -> bool:
        """One frame; False when the window has no area (minimized), then nothing is drawn."""
        bw, bh = self.wnd.buffer_size
        if bw < 1 or bh < 1:
            return False
        self._hot_reload()
        viewport = self.layout.free_area((bw, bh), self.wnd.size)
        if self.layout.settings_panel.size_picker.follow_window and tuple(self.store.live["render.size"]) != viewport[2:]:
            self.store.set("render.size", viewport[2:])
        if self.compare.on:
            self.compare.step_errors()  # before this frame's render: a step may render the frozen frame
        frame = self._render_scene(dt)
        self.layout.ray_panel.update(self.renderer)  # reads back only while its section is open
        if self.compare.on:
            self.compare.render(frame.time, dt)
        screen = self.wnd.fbo
        screen.use()
        self.ctx.viewport = (0, 0, bw, bh)
        screen.clear(*BACKGROUND)
        timers = self.renderer.timers
        view = self.views.get(self.layout.views_panel.active)
        with timers.scope("present"):
            view_image = view.render(frame) if view is not None else None
            if view_image is not None and self.layout.views_panel.full_window and not self.compare.on:
                shown = self.blit.fit(view_image, viewport, screen)
            else:  # compare mode takes the viewport; a debug view open meanwhile is A's, beside it
                image = self.compare.texture() if self.compare.on else frame["color"]
                shown = self.blit.fit(image, viewport, screen)
        self.shown_rect = ui_rect(shown, self.wnd.size, (bw, bh))
        self.layout.timings_panel.record(self.renderer.timings(), timers.cpu_ms[-1] if timers.cpu_ms else None,
                                         frame=(timers.frame_summary(), timers.untimed_ms()))
        self.layout.settings_panel.auto_info = (self.renderer.auto_choices(), self.renderer.resolution)
        with timers.scope("ui"):
            self._draw_ui(dt, view, view_image)
            self.ui.render(imgui.get_draw_data(), screen)
        self.layout.timings_panel.apply_mode(timers)  # outside every scope: it may forget them all
        if self.want_screenshot:
            self.want_screenshot = False
            try:
                self._notice(f"screenshot saved: {self.save_window(SCREENSHOT_DIR / time.strftime('psmlab-%Y%m%d-%H%M%S.png'))}")
            except PsmlabError as exc:
                self._notice(str(exc))
        return True

    def _render_scene(self, dt):
        self.clock.advance(self.store, dt)

        def render(settings):
            self.renderer.settings = settings
            return self.renderer.render()

        return self.store.render(render)

    def _hot_reload(self):
        now = time.perf_counter()
        if now - self._last_reload < HOT_RELOAD_PERIOD_S:
            return
        self._last_reload = now
        ok = [h for h in (*self.renderer.shaders.reload_changed(), *self.compare.hot_reload()) if h.error is None]
        if ok:
            self._notice(f"reloaded {len(ok)} shader program(s)")

    def _draw_ui(self, dt, view, view_image):
        imgui.get_io().delta_time = max(dt, 1e-4)
        imgui.new_frame()
        b_errors = self.compare.cmp.b.shaders.errors() if self.compare.on else ()
        errors = [e for e in (self.store.error, *self.renderer.shaders.errors(), *b_errors) if e]
        inputs = PanelInputs(self.scene, self.clock.t, self.store.live, errors, self.messages,
                             self.renderer.timings(), self.wnd.size, self.wnd.buffer_size, self.compare,
                             self.renderer.last_frame.stats if self.renderer.last_frame else None)
        events = self.layout.draw(self.ui, inputs, view, view_image, self.shown_rect)
        imgui.render()
        self.input.update_cursor()
        if events.settings is not None:
            self.store.change(events.settings)
        if events.scene is not None:
            self.switch_scene(events.scene)
        if events.screenshot:
            self.request_screenshot()
        if events.reset_camera:
            self.reset_camera()
        if events.pick is not None:
            self._pick(*events.pick)
        if events.compare is not None:
            self._compare_events(events.compare)

    def _compare_events(self, ev):
        if ev.start is not None:
            self.compare.start(self.renderer, self.scene, ev.start)
        if ev.stop:
            self.compare.stop()
        if ev.b_settings is not None:
            self.compare.set_b(ev.b_settings)
        if ev.swap:
            self.compare_swap()
        if ev.keep:
            self.compare_keep()

    def save_window(self, path: Path) -> Path:
        """The window's pixels, UI included, as a PNG at ``path`` (written atomically)."""
        from PIL import Image

        bw, bh = self.wnd.buffer_size
        # Read through a copy: moderngl's read of the window's own framebuffer names colour
        # attachment 0 as its read buffer, which the default framebuffer refuses
        # (GL_INVALID_OPERATION; the pixels came from the back buffer all the same).
        tex = self.ctx.texture((bw, bh), 4)
        copy = self.ctx.framebuffer([tex])
        try:
            self.ctx.copy_framebuffer(copy, self.wnd.fbo)
            pixels = np.frombuffer(copy.read(components=3), np.uint8)
        finally:
            copy.release()
            tex.release()
        buf = io.BytesIO()
        Image.fromarray(pixels.reshape(bh, bw, 3)[::-1]).save(buf, format="PNG")
        return atomic_write_bytes(path, buf.getvalue())

    def release(self):
        for v in self.views.values():
            v.release()
        self.blit.release()
        self.compare.stop()
        self.ui.release()
        self.renderer.release()
        implot.destroy_context()
        imgui.destroy_context()
