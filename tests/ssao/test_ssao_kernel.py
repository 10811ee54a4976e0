"""app/ssao/kernel.py: the jitter table, the offsets and the snapped addresses (numpy only)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from app.errors import PsmlabError
from app.ssao.kernel import (Kernel, effective_tile, inside_image, jitter_cell, jitter_table, kernel_texels, layer_of,
                             layer_size, sample_texels, sample_texels_in_layer)


def test_jitter_table_is_deterministic_and_spread():
    t = jitter_table()
    assert t.shape == (4, 4, 2)
    assert np.array_equal(t, jitter_table())
    rot, rad = t[..., 0].ravel(), t[..., 1].ravel()
    # 16 distinct rotations a 16th of a turn apart, 16 distinct radial offsets in (0, 1)
    assert np.allclose(np.sort(rot), 2 * math.pi * np.arange(16) / 16)
    assert np.allclose(np.sort(rad), (np.arange(16) + 0.5) / 16)
    # every 2x2 block: rotations a quarter turn apart (so the top-left block is a good 2x2 tile)
    for y in (0, 2):
        for x in (0, 2):
            block = np.sort(t[y:y + 2, x:x + 2, 0].ravel())
            assert np.allclose(np.diff(block), math.pi / 2)


def test_effective_tile_and_refusals():
    assert effective_tile(1, 4) == 4 and effective_tile(1, 2) == 2
    assert effective_tile(4, 4) == 4 and effective_tile(4, 2) == 2
    assert effective_tile(2, 4) == 2  # 2x2 layers can hold one jitter cell only with a 2x2 tile
    with pytest.raises(PsmlabError, match="ssao.interleave"):
        effective_tile(3, 4)
    with pytest.raises(PsmlabError, match="ssao.jitter_tile"):
        effective_tile(1, 8)


def test_layer_size_is_idivup():
    assert layer_size((1921, 1201), 4) == (481, 301)
    assert layer_size((1921, 1201), 2) == (961, 601)
    assert layer_size((1, 1), 4) == (1, 1)
    assert layer_size((1920, 1200), 4) == (480, 300)


@pytest.mark.parametrize("n,tile", [(2, 2), (4, 4), (4, 2)])
def test_layer_jitter_is_the_baseline_jitter_at_its_pixels(n, tile):
    k = Kernel.for_mode(16, 100.0, n, tile)
    for py in range(8):
        for px in range(8):
            layer, _, _ = layer_of(px, py, n)
            assert k.cell_of_layer(layer) == jitter_cell(px, py, tile)


@pytest.mark.parametrize("n", [2, 4])
@pytest.mark.parametrize("radius", [3.0, 37.5, 256.0])
def test_snapped_samples_stay_in_the_pixel_layer_and_near_the_baseline(n, radius):
    size = (1921, 1201)
    rng = np.random.default_rng(1)
    for px, py in rng.integers(0, 1200, size=(20, 2)):
        tile = effective_tile(n)
        base = sample_texels(px, py, 1, radius, 24, size, jitter_tile=tile)
        snapped = sample_texels(px, py, n, radius, 24, size)
        assert snapped.shape == (24, 2) and snapped.dtype == np.int32
        assert np.all(snapped % n == np.array([px % n, py % n]))  # the layer's grid, aligned with the centre
        # same jitter, only the rounding differs: at most N/2 + 1/2 px per axis
        assert np.abs(snapped - base).max() <= n / 2 + 0.5
        layer, grid = sample_texels_in_layer(px, py, n, radius, 24, size)
        assert layer == (px % n) + n * (py % n)
        assert np.array_equal(grid * n + np.array([px % n, py % n]), snapped)


def test_samples_fill_the_disk_of_the_radius():
    k = Kernel.for_mode(32, 200.0, 1, 4)
    off = k.offset_table().astype(np.float64)  # (16, 32, 2)
    r = np.hypot(off[..., 0], off[..., 1])
    assert r.max() <= 200.0 + 1.0 and r.min() < 40.0
    assert len({tuple(row.ravel()) for row in k.offset_table()}) == 16  # each cell its own pattern


def test_radius_zero_and_off_image_samples():
    assert not Kernel.for_mode(8, 0.0, 4).offset_table().any()
    texels = sample_texels(0, 0, 1, 500.0, 32, (97, 61))
    inside = inside_image(texels, (97, 61))
    assert 0 < inside.sum() < 32  # a corner pixel's large kernel is mostly outside the image
    with pytest.raises(ValueError):
        sample_texels(97, 0, 1, 8.0, 8, (97, 61))


@pytest.mark.parametrize("radius", [64.0, 37.5])
def test_reference_kernel_is_one_unjittered_cell(radius):
    """The module doc's spiral at rotation 0 and radial offset 1/2 (the middle of a cell), recomputed
    here in float64 from the doc: sample i of 256 at r = sqrt((i + 1/2) / 256) and angle
    i x the golden angle (2 pi (1 - 1/phi), phi the golden ratio), scaled by the radius and snapped
    to the pixel grid by floor(x + 1/2); every pixel reads that one row, unshifted."""
    k = Kernel.reference_kernel(radius)
    table = k.offset_table()
    assert table.shape == (1, 256, 2) and table.dtype == np.int32
    i = np.arange(256, dtype=np.float64)
    golden = 2.0 * math.pi * (1.0 - 2.0 / (1.0 + math.sqrt(5.0)))
    r = np.sqrt((i + 0.5) / 256.0)
    exact = radius * np.stack([r * np.cos(golden * i), r * np.sin(golden * i)], axis=-1)
    want = np.floor(exact + 0.5)
    # Where the float64 offset lies within 1e-9 of a half pixel, either neighbour is an honest rounding.
    tie = np.abs(exact - np.floor(exact) - 0.5) < 1e-9
    assert np.array_equal(table[0][~tie], want[~tie].astype(np.int32))
    assert tie.sum() <= 2 and (np.abs(table[0] - exact) <= 0.5 + 1e-9).all()
    for px, py in ((0, 0), (1, 2), (3, 3), (7, 5)):  # no jitter: every pixel the same row
        assert np.array_equal(kernel_texels(k, px, py, (16, 16)), np.array([px, py], np.int32) + table[0])
