"""Mouse and keys outside the UI: the orbit camera's edits, click-to-pick, and the key bindings.

``CameraInput`` turns events that Dear ImGui did not take into edits of an
app.renderer.OrbitCamera: a left drag orbits (ORBIT_DEG_PER_PX degrees a pixel, pitch kept
inside +-PITCH_LIMIT_DEG so the view never flips over the pole), a right drag pans (one pixel
moves the target by what a pixel covers at the target's distance), the wheel zooms. A left
press and release closer than CLICK_SLOP_PX is a click: it picks the pixel under it instead.
Buttons are named "left", "right", "middle"; the window maps its toolkit's codes to these, so
this module needs no window and no UI toolkit.
"""
from __future__ import annotations

import math

import numpy as np

ORBIT_DEG_PER_PX = 0.3
ZOOM_PER_NOTCH = 0.9
PITCH_LIMIT_DEG = 89.0
CLICK_SLOP_PX = 4  # a press and release closer than this pick a pixel instead of orbiting
# How near and far the wheel may bring the camera, in multiples of its near and far planes.
ZOOM_MIN_NEARS, ZOOM_MAX_FARS = 4.0, 0.5

# (toolkit key name, action, what it does): the panel's help lists these; the viewer runs the
# action of a pressed key. F11 has none here: moderngl-window toggles fullscreen itself.
KEY_BINDINGS = (
    ("F1", "toggle_panel", "show / hide the panel"),
    ("R", "reset_camera", "reset the camera to the scene's"),
    ("P", "screenshot", "screenshot of the window to screenshots/"),
    ("SPACE", "toggle_animate", "pause / resume scene time (render.animate)"),
    ("X", "compare_swap", "compare mode: swap A and B"),
    ("K", "compare_keep", "compare mode: copy B into A (keep this)"),
    ("F11", None, "fullscreen"),
    ("ESCAPE", "quit", "quit"),
)
_HELP_NAMES = {"SPACE": "Space", "ESCAPE": "Esc"}
KEYS = tuple((_HELP_NAMES.get(name, name), what) for name, _, what in KEY_BINDINGS)


class CameraInput:
    """The drag in progress and where a left press began; edits the camera it is handed."""

    def __init__(self):
        self.dragging = False  # a drag that started outside the UI is on
        self.press_at: tuple[float, float] | None = None  # where a left press outside the UI began

    def press(self, x: float, y: float, button: str, captured: bool) -> None:
        """A button went down; ``captured``: Dear ImGui took it (then no orbit, no pick)."""
        self.dragging = not captured
        self.press_at = (x, y) if not captured and button == "left" else None

    def release(self, x: float, y: float, button: str, still_down: bool) -> tuple[float, float] | None:
        """A button went up; returns the position to pick when it ends a click, else None.
        ``still_down``: another button is still held (the drag goes on)."""
        press, self.press_at = self.press_at, None
        if not still_down:
            self.dragging = False
        if press is not None and button == "left" and math.hypot(x - press[0], y - press[1]) < CLICK_SLOP_PX:
            return (x, y)
        return None

    def drag(self, camera, dx: float, dy: float, held: str | None, render_size, window_height_px: int) -> None:
        """The mouse moved (dx, dy) px with ``held`` down: orbit (left) or pan (right)."""
        if not self.dragging:
            return
        if held == "left":
            camera.yaw_deg -= dx * ORBIT_DEG_PER_PX
            camera.pitch_deg = float(np.clip(camera.pitch_deg + dy * ORBIT_DEG_PER_PX, -PITCH_LIMIT_DEG, PITCH_LIMIT_DEG))
        elif held == "right":
            view = camera.state(render_size).view
            right, up = view[:3, 0].astype(np.float64), view[:3, 1].astype(np.float64)
            world_per_px = camera.distance * 2.0 * math.tan(math.radians(camera.fov_y_deg) / 2) / max(window_height_px, 1)
            camera.target = camera.target - right * dx * world_per_px + up * dy * world_per_px

    @staticmethod
    def scroll(camera, notches: float) -> None:
        """The wheel turned ``notches`` (positive: towards the target)."""
        lo, hi = camera.near * ZOOM_MIN_NEARS, camera.far * ZOOM_MAX_FARS
        camera.distance = float(np.clip(camera.distance * ZOOM_PER_NOTCH ** notches, lo, hi))


def key_actions(keys) -> dict:
    """{toolkit key code: action name} for ``keys`` (moderngl-window's ``wnd.keys``)."""
    return {getattr(keys, name): action for name, action, _ in KEY_BINDINGS if action is not None}
