"""CameraInput: drags orbit and pan, the wheel zooms, a click picks; key bindings."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from app.renderer import OrbitCamera
from app.ui.camera_input import (CLICK_SLOP_PX, KEY_BINDINGS, KEYS, ORBIT_DEG_PER_PX, PITCH_LIMIT_DEG,
                                 ZOOM_PER_NOTCH, CameraInput, key_actions)

SIZE = (640, 360)


@pytest.fixture
def camera():
    return OrbitCamera(np.array([1.0, 2.0, 3.0]), 10.0, 30.0, 20.0, 60.0, 0.1, 100.0)


def _drag(inp, camera, steps, held="left", start=(100.0, 100.0)):
    inp.press(*start, held, captured=False)
    x, y = start
    for dx, dy in steps:
        x, y = x + dx, y + dy
        inp.drag(camera, dx, dy, held, SIZE, SIZE[1])
    return inp.release(x, y, held, still_down=False)


def test_a_left_drag_orbits_by_the_pixels(camera):
    inp = CameraInput()
    pick = _drag(inp, camera, [(10, 0), (15, 4), (5, 1)])  # 30 px right, 5 px down
    assert pick is None
    assert camera.yaw_deg == pytest.approx(30.0 - 30 * ORBIT_DEG_PER_PX)
    assert camera.pitch_deg == pytest.approx(20.0 + 5 * ORBIT_DEG_PER_PX)
    assert not inp.dragging


def test_pitch_is_clamped(camera):
    inp = CameraInput()
    _drag(inp, camera, [(0, 2000)])
    assert camera.pitch_deg == PITCH_LIMIT_DEG
    _drag(inp, camera, [(0, -5000)])
    assert camera.pitch_deg == -PITCH_LIMIT_DEG


def test_a_click_picks_instead_of_orbiting(camera):
    inp = CameraInput()
    step = CLICK_SLOP_PX * 0.6  # the press and release are CLICK_SLOP_PX * 0.6 * sqrt(2) apart < CLICK_SLOP_PX
    pick = _drag(inp, camera, [], start=(50.0, 60.0))
    assert pick == (50.0, 60.0)
    inp.press(50.0, 60.0, "left", captured=False)
    assert inp.release(50.0 + step, 60.0 + step, "left", still_down=False) == (50.0 + step, 60.0 + step)
    inp.press(50.0, 60.0, "left", captured=False)
    assert inp.release(50.0 + CLICK_SLOP_PX, 60.0, "left", still_down=False) is None  # at the slop: a drag
    inp.press(50.0, 60.0, "right", captured=False)
    assert inp.release(50.0, 60.0, "right", still_down=False) is None  # only the left button picks


def test_the_ui_keeps_what_it_captures(camera):
    inp = CameraInput()
    inp.press(10.0, 10.0, "left", captured=True)
    inp.drag(camera, 40, 40, "left", SIZE, SIZE[1])
    assert (camera.yaw_deg, camera.pitch_deg) == (30.0, 20.0)
    assert inp.release(10.0, 10.0, "left", still_down=False) is None


def test_a_right_drag_pans_one_pixel_of_the_target_plane(camera):
    inp = CameraInput()
    before = camera.target.copy()
    _drag(inp, camera, [(20, -10)], held="right")
    # Closed form: the camera's right and up axes from yaw and pitch (y up, eye at +z for yaw 0).
    yaw, pitch = math.radians(30.0), math.radians(20.0)
    forward = -np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    world_per_px = 10.0 * 2.0 * math.tan(math.radians(30.0)) / SIZE[1]
    moved = camera.target - before
    assert np.linalg.norm(moved) == pytest.approx(world_per_px * math.hypot(20, 10), rel=1e-4)
    assert moved @ right == pytest.approx(-20 * world_per_px, rel=1e-3)
    assert moved @ up == pytest.approx(-10 * world_per_px, rel=1e-3)


def test_the_wheel_zooms_within_the_planes(camera):
    CameraInput.scroll(camera, 2)
    assert camera.distance == pytest.approx(10.0 * ZOOM_PER_NOTCH ** 2)
    CameraInput.scroll(camera, 200)
    assert camera.distance == pytest.approx(0.1 * 4)
    CameraInput.scroll(camera, -500)
    assert camera.distance == pytest.approx(100.0 * 0.5)


def test_key_bindings():
    keys = SimpleNamespace(F1=290, R=82, P=80, SPACE=32, X=88, K=75, F11=300, ESCAPE=256)
    assert key_actions(keys) == {290: "toggle_panel", 82: "reset_camera", 80: "screenshot", 32: "toggle_animate",
                                 88: "compare_swap", 75: "compare_keep", 256: "quit"}
    assert [k for k, _ in KEYS] == ["F1", "R", "P", "Space", "X", "K", "F11", "Esc"]
    assert len(KEYS) == len(KEY_BINDINGS)
