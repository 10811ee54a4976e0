"""The interactive window: the renderer's image, an orbit camera on the mouse, and the tuning UI.

``run_window`` opens a resizable moderngl-window window (pyglet, OpenGL 4.5 core) and runs an
app.ui.viewer.Viewer in it. Each frame: render the scene at render.size (the window's size
unless a fixed resolution is picked, then scaled to fit), show it (or a full-window debug view),
then draw the Dear ImGui panel on top. Scripted runs (``frames=N``) render N frames at a fixed
1/60 s step, save the window's pixels (UI included) to ``screenshot`` and return 0; with a
``frame_log`` they also write the frame intervals (the window's frame rate) as JSON. With
``compare_b`` it opens in compare mode (app/ui/compare_mode.py) with those settings as side B.

``backend="headless"`` runs the same viewer, UI drawn, in moderngl-window's headless window: an
EGL context on the GPU and an offscreen framebuffer in place of the window's, for a scripted run
where no display reaches the GPU (the GPU machine has none; whether a GLX window under a carried
Xvfb renders on its GPU is what docs/gpu-xvfb.sh tries). Its ``swap_buffers`` keeps at most
SWAP_FRAMES_IN_FLIGHT frames queued, as a double-buffered swap chain does, instead of the
headless window's ``finish`` per frame, so the frame log measures the same pipelined
max(CPU, GPU) a real window shows, less the present.

User errors never end the session: a setting the GPU refuses, a bad preset or a shader that
fails to hot-reload shows its message in the panel and the last good state keeps running.
Only this module and app/ui/* import imgui or a window toolkit; app.cli imports this one only
when a window opens, so the headless commands load neither.

The system's libGLX is loaded before imgui_bundle (load_system_glx): the imgui_bundle wheel
carries its own copy of libglvnd's libGLX and libOpenGL, and when the GLX vendor is forced
(``__GLX_VENDOR_LIBRARY_NAME``, as NVIDIA's is on the GPU machine) the copy loaded first takes
the vendor library, and the window's GLX then finds no config at all ("No standard config is
available"; seen with Mesa's vendor forced under Xvfb).
"""
from __future__ import annotations

import ctypes


def load_system_glx() -> None:
    """Load the system's libGLX (libglvnd's soname, found as the dynamic loader finds it; no
    ``ctypes.util.find_library``, which runs ldconfig at every start) globally, if it is there."""
    try:
        ctypes.CDLL("libGLX.so.0", mode=ctypes.RTLD_GLOBAL)
    except OSError:
        pass  # no GLX here: a pyglet window cannot open either, and says so


load_system_glx()  # before app.ui.viewer imports imgui_bundle

# the imports below come after the system's GLX
from app.bench.window_log import FrameLog
from app.errors import PsmlabError
from app.scene import load_scene
from app.settings import Settings
from app.ui.debug_views import view_spec
from app.ui.viewer import Viewer


WINDOW_BACKENDS = ("pyglet", "headless")
SWAP_FRAMES_IN_FLIGHT = 2


def run_window(scene_path, settings: Settings, frames: int | None = None, screenshot=None,
               debug_view: str | None = None, preset: str | None = None, compare_b: Settings | None = None,
               compare_view: str | None = None, frame_log=None, backend: str = "pyglet") -> int:
    """Open the window; returns the exit code (0). Bad input raises PsmlabError before it opens.
    With ``frame_log`` (a path; needs ``frames``) the run's frame intervals are written there as
    JSON (app/bench/window_log.py)."""
    if debug_view is not None:
        view_spec(debug_view)
    if screenshot is not None and frames is None:
        raise PsmlabError("a window screenshot needs frames=N (how many frames to run before saving)")
    if frame_log is not None and frames is None:
        raise PsmlabError("a frame log needs frames=N (how many frames to time)")
    if frames is not None and frames < 1:
        raise PsmlabError(f"frames={frames}: expected a positive number of frames")
    if backend not in WINDOW_BACKENDS:
        raise PsmlabError(f"window backend {backend!r}: expected one of {', '.join(WINDOW_BACKENDS)}")
    if backend == "headless" and frames is None:
        raise PsmlabError("the headless window needs frames=N: it has no display to close it from")
    scene = load_scene(scene_path)
    size = tuple(settings["render.size"])
    wnd = _open_headless(size) if backend == "headless" else _open_window(size, vsync=frames is None)
    viewer = None
    try:
        viewer = Viewer(wnd, scene, settings, debug_view=debug_view, preset=preset, scripted=frames is not None)
        if compare_b is not None:
            viewer.start_compare(compare_b, compare_view)
        log = FrameLog(frames) if frame_log is not None else None
        code = viewer.run(frames, screenshot, log)
        if log is not None:
            log.write(frame_log, viewer.renderer, wnd.buffer_size, window_backend=backend)
        return code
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


class SwapThrottle:
    """At most ``depth`` frames queued on the GPU, as a swap chain of that many images keeps them:
    at each frame's end a one-word GPU copy into the ring slot of that frame; before it, reading the
    slot back waits for the frame ``depth`` frames earlier (the copy is ordered after all of that
    frame's commands). The GPU does 4 bytes of copying a frame; the CPU waits only when ahead."""

    def __init__(self, ctx, depth: int = SWAP_FRAMES_IN_FLIGHT):
        self.ctx = ctx
        self.source = ctx.buffer(reserve=4)
        self.slots = [ctx.buffer(reserve=4) for _ in range(depth)]
        self.frame = 0
        self.waits = 0

    def end_frame(self):
        slot = self.slots[self.frame % len(self.slots)]
        if self.frame >= len(self.slots):
            slot.read()  # blocks until the copy of ``depth`` frames ago has run
            self.waits += 1
        self.ctx.copy_buffer(slot, self.source)
        self.frame += 1

    def release(self):
        for b in (self.source, *self.slots):
            b.release()


def _open_headless(size):
    try:
        import moderngl_window
        from moderngl_window.context.headless import Window

        class HeadlessWindow(Window):
            def swap_buffers(self):
                self._frames += 1
                self.throttle.end_frame()

            def destroy(self):
                self.throttle.release()
                super().destroy()

        wnd = HeadlessWindow(title="psmlab", gl_version=(4, 5), size=size, backend="egl")
        wnd.throttle = SwapThrottle(wnd.ctx)
    except Exception as exc:  # moderngl's and EGL's errors: no GL 4.5 context here
        raise PsmlabError(f"cannot open a headless OpenGL 4.5 window through EGL ({type(exc).__name__}: {exc})") from None
    moderngl_window.activate_context(window=wnd)
    return wnd
