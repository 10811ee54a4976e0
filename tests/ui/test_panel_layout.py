"""The window's geometry: panel width, the area beside it, the blit's fit, UI coordinates."""
from __future__ import annotations

import pytest

from app.ui.layout import PANEL_WIDTH_PX, fit_viewport, free_area, panel_width_px, ui_rect


@pytest.mark.parametrize("window_w, expect", [(2000, PANEL_WIDTH_PX), (1280, 384), (960, 320), (512, 320), (300, 320)])
def test_panel_width(window_w, expect):
    # At most 400 px, else 30 % of the window (issue 35: it was 44 % of 960), never under 320 px.
    assert panel_width_px(window_w) == expect


def test_free_area_beside_the_panel():
    assert free_area((1280, 720), 426.7, show_panel=True) == (426, 0, 854, 720)
    assert free_area((1280, 720), 426.7, show_panel=False) == (0, 0, 1280, 720)
    # Less than 30 % of the window left beside the panel: the view goes under it.
    assert free_area((600, 400), 430.0, show_panel=True) == (0, 0, 600, 400)
    assert free_area((600, 400), 420.0, show_panel=True) == (420, 0, 180, 400)


def test_fit_keeps_the_aspect_and_centres():
    assert fit_viewport((1280, 720), (0, 0, 1280, 720)) == (0, 0, 1280, 720)
    assert fit_viewport((640, 360), (0, 0, 1280, 1000)) == (0, 140, 1280, 720)  # 2x, centred in y
    assert fit_viewport((100, 100), (400, 0, 800, 400)) == (600, 0, 400, 400)  # square in a wide area
    assert fit_viewport((1000, 10), (0, 0, 50, 50)) == (0, 24, 50, 1)  # never under one pixel


def test_ui_rect_flips_y_and_scales():
    # GL origin bottom-left -> UI origin top-left; a 2x framebuffer (HiDPI) halves the coordinates.
    assert ui_rect((0, 140, 1280, 720), (1280, 1000), (1280, 1000)) == (0.0, 140.0, 1280.0, 720.0)
    assert ui_rect((100, 0, 400, 200), (1280, 1000), (1280, 1000)) == (100.0, 800.0, 400.0, 200.0)
    assert ui_rect((100, 0, 400, 200), (640, 500), (1280, 1000)) == (50.0, 400.0, 200.0, 100.0)
