"""app/ssao/reference.py: the error metrics and the read-backs against values written by hand,
and the error table of the modes against the reference on the default scene."""
from __future__ import annotations

import numpy as np
import pytest

from app.passes.geometry import GeometryPass
from app.ssao.reference import (AoError, ao_error_table, ao_errors, error_table_markdown, read_ao,
                                texture_to_array)
from tests.conftest import small_settings

SIZE = (160, 96)


def test_ao_errors_are_the_mean_and_99th_percentile_over_the_mask():
    ref = np.zeros((10, 12), np.float32)
    ao = np.zeros_like(ref)
    mask = np.zeros(ref.shape, bool)
    mask[:, :10] = True  # 100 pixels
    ao[mask] = np.arange(100) / 100.0  # |diff| = 0, 0.01, ..., 0.99
    ao[~mask] = 5.0  # outside the mask: must not count
    mean, p99 = ao_errors(ao, ref, mask)
    assert mean == pytest.approx(0.495, abs=1e-6)
    # numpy's linear percentile of 100 sorted values: index 0.99 * 99 = 98.01 -> 0.98 + 0.01 * 0.01
    assert p99 == pytest.approx(0.9801, abs=1e-6)
    assert ao_errors(ao, ref, np.zeros(ref.shape, bool)) == (0.0, 0.0)


def test_error_table_markdown_is_radius_down_mode_across():
    rows = [AoError(4.0, 1, "raster", 0.01, 0.1, 0.2), AoError(4.0, 4, "compute", 0.02, 0.25, 0.3),
            AoError(64.0, 1, "raster", 0.001, 0.01, 0.02), AoError(64.0, 4, "compute", 0.0025, 0.03, 0.04)]
    assert error_table_markdown(rows) == (
        "| radius (px) | full-res raster | 4x4 compute |\n"
        "| --- | --- | --- |\n"
        "| 4 | 0.0100 / 0.100 / 0.200 | 0.0200 / 0.250 / 0.300 |\n"
        "| 64 | 0.0010 / 0.010 / 0.020 | 0.0025 / 0.030 / 0.040 |")


class _Frame(dict):
    def __init__(self, size, **resources):
        super().__init__(resources)
        self.size = size


def test_read_backs_are_top_row_first(ctx):
    rows = np.array([[0.0, 0.25, 0.5], [0.75, 1.0, 0.125]], np.float16)  # GL rows: bottom first
    tex = ctx.texture((3, 2), 1, rows.tobytes(), dtype="f2")
    neutral = ctx.texture((1, 1), 1, np.ones(1, np.float16).tobytes(), dtype="f2")
    try:
        assert np.array_equal(texture_to_array(tex), rows[::-1].astype(np.float32))
        assert np.array_equal(read_ao(_Frame((3, 2), ao=tex)), rows[::-1].astype(np.float32))
        assert np.array_equal(read_ao(_Frame((3, 2), ao=neutral)), np.ones((2, 3), np.float32))
    finally:
        tex.release()
        neutral.release()


def test_reference_error_table(make_renderer, ctx, default_scene):
    ctx.detect_framebuffer(0).use()  # a framebuffer an earlier test released may still be bound
    renderer = make_renderer(default_scene, small_settings(default_scene, **{"render.size": SIZE}),
                             pipeline=[GeometryPass])
    rows = ao_error_table(renderer, radii=(4, 64), samples=16)
    assert len(rows) == 2 * 3
    by = {(r.radius_px, r.interleave): r for r in rows}
    for r in rows:
        assert 0.0 <= r.mean_abs <= r.p99_abs + 1e-9 <= 1.0 and 0.0 <= r.mean_abs_occluded <= 1.0
    # the talk: small kernels lose detail when interleaved, large ones look the same
    assert by[(4, 4)].p99_abs > 2 * by[(4, 1)].p99_abs
    assert by[(64, 4)].p99_abs < 1.3 * by[(64, 1)].p99_abs
    table = error_table_markdown(rows)
    assert table.count("\n") == 3 and "4x4 raster" in table
