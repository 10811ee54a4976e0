"""The texture-cache model on hand-made address streams whose hit rates are known exactly,
then on SSAO sampling patterns (fixed vs random, full-res jittered vs interleaved)."""
from collections import OrderedDict
import importlib.util

import numpy as np
import pytest

from app.errors import PsmlabError
from app.ssao.cache_model import (CacheConfig, Schedule, modeled_hit_rates, modeled_stats, simulate_lru,
                                       stats_of_trace)

TEX = (256, 256)


def run_stream(x, y, cfg=CacheConfig(), steps=None):
    """Fetches in order, each its own lock step unless ``steps`` groups them; one cache."""
    x, y = np.asarray(x), np.asarray(y)
    steps = np.arange(len(x)) if steps is None else np.asarray(steps)
    return stats_of_trace(x, y, 0, steps, 0, TEX, cfg)


def reference_lru(set_id, tag, ways):
    """The textbook LRU, one OrderedDict per set: the oracle for the vectorized simulation."""
    sets, hits = {}, []
    for s, t in zip(set_id, tag):
        lines = sets.setdefault(s, OrderedDict())
        hits.append(t in lines)
        if t in lines:
            lines.move_to_end(t)
        else:
            lines[t] = None
            if len(lines) > ways:
                lines.popitem(last=False)
    return np.array(hits)


def test_same_texel_hits_all_but_the_first():
    n = 50
    stats = run_stream(np.full(n, 17), np.full(n, 9))
    assert (stats.queries, stats.hits) == (n, n - 1)
    assert stats.hit_rate == pytest.approx((n - 1) / n)


def test_same_texel_in_one_lock_step_is_one_query_when_coalesced():
    x, y = np.full(32, 5), np.full(32, 5)
    assert run_stream(x, y, steps=np.zeros(32)).queries == 1
    per_fetch = run_stream(x, y, CacheConfig(coalesce=False), steps=np.zeros(32))
    assert (per_fetch.queries, per_fetch.hits) == (32, 31)


def test_a_new_line_every_access_never_hits():
    # Walk down one column of lines: every fetch is the first touch of its line.
    y = np.arange(0, 256, 4)
    stats = run_stream(np.zeros_like(y), y)
    assert stats.queries == len(y) and stats.hits == 0


@pytest.mark.parametrize("ways", [1, 2, 4, 8])
def test_lru_thrashes_when_ways_plus_one_lines_cycle_in_a_set(ways):
    cfg = CacheConfig(ways=ways)
    gx, gy = cfg.set_grid
    lw, lh = cfg.line_texels
    # Lines (0, gy*k) all map to set 0; cycle ways+1 of them.
    k = np.tile(np.arange(ways + 1), 20)
    assert run_stream(np.zeros_like(k), k * gy * lh, cfg).hits == 0
    # ``ways`` lines fit: only the first round misses.
    k = np.tile(np.arange(ways), 20)
    stats = run_stream(np.zeros_like(k), k * gy * lh, cfg)
    assert stats.hits == len(k) - ways


@pytest.mark.parametrize("line_texels", [(8, 4), (4, 4), (16, 2)])
def test_raster_walk_misses_once_per_line(line_texels):
    cfg = CacheConfig(line_texels=line_texels)
    lw, lh = line_texels
    # A raster walk over a band as wide as the set grid: a row of lines stays cached while the
    # walk crosses its lh texel rows, so each line misses exactly once.
    width, height = cfg.set_grid[0] * lw, 8 * lh
    y, x = np.mgrid[0:height, 0:width]
    stats = run_stream(x.ravel(), y.ravel(), cfg)
    assert stats.queries == width * height
    assert stats.hit_rate == pytest.approx(1 - 1 / (lw * lh))


def test_vectorized_lru_matches_the_textbook_lru():
    rng = np.random.default_rng(7)
    for ways in (1, 3, 4):
        set_id = rng.integers(0, 5, 4000)
        tag = rng.integers(0, 12, 4000) * 5 + set_id  # a tag lives in one set, as a line does
        np.testing.assert_array_equal(simulate_lru(set_id, tag, ways), reference_lru(set_id, tag, ways))


def test_sets_of_different_caches_do_not_share_lines():
    # The same line on two SMs misses on each.
    stats = stats_of_trace(np.array([3, 3, 3, 3]), np.array([3, 3, 3, 3]), 0, np.arange(4), np.array([0, 1, 0, 1]), TEX)
    assert (stats.queries, stats.hits) == (4, 2)


def test_bad_cache_parameters_are_refused():
    with pytest.raises(PsmlabError, match="ways"):
        CacheConfig(ways=0)
    with pytest.raises(PsmlabError, match="line_texels"):
        CacheConfig(line_texels=(0, 4))
    with pytest.raises(PsmlabError, match="warps"):
        Schedule(warp=(8, 4), tile=(12, 16))
    with pytest.raises(PsmlabError, match="region"):
        modeled_hit_rates(size=(64, 64), region=(32, 32, 64, 64), kernel=fixed_kernel)


# --- sampling patterns --------------------------------------------------------------------

OFFSETS = np.random.default_rng(3).uniform(-1, 1, (16, 2))


def fixed_kernel(px, py, interleave, radius_px, samples, size):
    """Every pixel uses the same offsets (the talk's 'fixed sampling pattern')."""
    off = np.rint(OFFSETS[:samples] * radius_px)
    return px[:, None] + off[None, :, 0], py[:, None] + off[None, :, 1]


def random_kernel(px, py, interleave, radius_px, samples, size):
    """Offsets drawn per pixel (the talk's 'random sampling pattern')."""
    rng = np.random.default_rng(px * 7919 + py)
    off = np.rint(rng.uniform(-1, 1, (len(px), samples, 2)) * radius_px)
    return px[:, None] + off[..., 0], py[:, None] + off[..., 1]


def test_fixed_pattern_beats_random_pattern():
    kw = dict(size=(512, 512), radius_px=64, samples=8, region=(128, 128, 128, 128), interleaves=(1,))
    fixed = modeled_hit_rates(kernel=fixed_kernel, **kw)[1]
    rand = modeled_hit_rates(kernel=random_kernel, **kw)[1]
    assert fixed > rand + 0.3, (fixed, rand)


def test_a_warp_with_a_fixed_pattern_hits_within_each_lock_step_when_not_coalesced():
    # One 8x4 warp alone (the region is the warp): the 32 lanes of a sample fetch an 8x4 block
    # of texels, at most 4 lines, so at least 28 of 32 fetches per sample hit.
    cfg = CacheConfig(coalesce=False)
    stats = modeled_stats((64, 64), 1, 16, 8, region=(16, 16, 8, 4), cfg=cfg, kernel=fixed_kernel)
    assert stats.queries == 32 * 8
    assert stats.hit_rate >= 28 / 32


HAS_SSAO_KERNEL = importlib.util.find_spec("app.ssao.kernel") is not None


@pytest.mark.skipif(not HAS_SSAO_KERNEL, reason="app/ssao/kernel.py (SSAO engineer) is not in this checkout")
def test_interleaved_4x4_beats_full_res_jittered_at_a_large_radius():
    rates = modeled_hit_rates(size=(1920, 1200), radius_px=128, samples=16, region=(896, 536, 128, 128))
    assert rates[4] > rates[1] + 0.15, rates
    assert rates[1] <= rates[2] <= rates[4], rates


@pytest.mark.skipif(not HAS_SSAO_KERNEL, reason="app/ssao/kernel.py (SSAO engineer) is not in this checkout")
@pytest.mark.parametrize("interleave", [1, 2, 4])
def test_model_streams_are_the_ssao_kernels_addresses(interleave):
    from app.ssao import kernel as ssao_kernel
    from app.ssao.cache_model import ssao_texels

    size, radius, samples = (250, 130), 40.0, 12
    px, py = np.array([0, 1, 2, 3, 77, 130, 249]), np.array([0, 5, 2, 129, 64, 3, 100])
    gx, gy = ssao_texels(px, py, interleave, radius, samples, size)
    for i in range(len(px)):
        full = ssao_kernel.sample_texels(int(px[i]), int(py[i]), interleave, radius, samples, size)
        inside = ssao_kernel.inside_image(full, size)
        if interleave == 1:
            want = full
        else:
            want = ssao_kernel.sample_texels_in_layer(int(px[i]), int(py[i]), interleave, radius, samples, size)[1]
        np.testing.assert_array_equal(gx[i][inside], want[inside, 0])
        np.testing.assert_array_equal(gy[i][inside], want[inside, 1])
        assert (gx[i][~inside] == -1).all()


def test_one_region_for_every_caller():
    """capture, the bench's calibration and the default of modeled_stats model the same centre
    square of MODEL_REGION_PX (issue 14: capture modeled 128², the bench 256²)."""
    import inspect

    from app import capture
    from app.bench import calibration
    from app.ssao.cache_model import MODEL_REGION_PX, centre_region
    from app.ui import sampling_grid

    assert centre_region((1920, 1200)) == (960 - 64, 600 - 64, 128, 128) and MODEL_REGION_PX == 128
    assert centre_region((100, 40)) == (0, 0, 100, 40)
    size = (640, 400)
    default = modeled_stats(size, 4, 64.0, 8)
    assert default == modeled_stats(size, 4, 64.0, 8, region=centre_region(size))
    assert default != modeled_stats(size, 4, 64.0, 8, region=(0, 0, 256, 256))
    assert "centre_region" in inspect.getsource(capture.modeled_cache)
    assert inspect.signature(calibration.modeled_misses).parameters["region_px"].default == MODEL_REGION_PX
    assert sampling_grid.MODEL_REGION_PX is MODEL_REGION_PX


def test_jitter_tile_and_sample_order_reach_the_model():
    from app.ssao import kernel as ssao_kernel
    from app.ssao.cache_model import ssao_texels

    size, px, py = (250, 130), np.array([5, 77, 130]), np.array([9, 64, 3])
    for tile in (2, 4):
        for order in ("spiral", "rows"):
            gx, gy = ssao_texels(px, py, 1, 40.0, 12, size, jitter_tile=tile, order=order)
            for i in range(len(px)):
                want = ssao_kernel.sample_texels(int(px[i]), int(py[i]), 1, 40.0, 12, size, tile, order)
                inside = ssao_kernel.inside_image(want, size)
                np.testing.assert_array_equal(np.stack([gx[i], gy[i]], -1)[inside], want[inside])
    rates = {t: modeled_stats((640, 400), 1, 64.0, 16, jitter_tile=t).hit_rate for t in (2, 4)}
    assert rates[2] != rates[4]  # a 2x2 tile repeats offsets twice as often
    # 2x2 interleaving runs with a 2x2 tile whatever the setting says (kernel.effective_tile)
    assert modeled_stats((640, 400), 2, 64.0, 16, jitter_tile=4) == modeled_stats((640, 400), 2, 64.0, 16, jitter_tile=2)


@pytest.mark.skipif(not HAS_SSAO_KERNEL, reason="app/ssao/kernel.py (SSAO engineer) is not in this checkout")
def test_command_prints_modeled_rates(capsys):
    from app.ssao.cache_model import main

    assert main(["--size", "320x192", "--radius-px", "64", "--samples", "8"]) == 0
    out = capsys.readouterr().out
    assert "full-res jittered" in out and "4x4 interleaved" in out and out.count("(modeled)") == 3
