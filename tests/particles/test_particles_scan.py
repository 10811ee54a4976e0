"""exclusive_scan (app/particles/sort.py) on a 2D grid of work groups: the tiled blend's bins at
the schema's largest render size are ~500K scan tiles, more than one row of work groups holds on
a driver with GL's minimum of 65535 (llvmpipe: the dispatch is refused, GL_INVALID_VALUE, and
nothing is scanned). Here the row is made 3 groups long, so a few thousand entries take the 2D
path, its last row only partly real."""
import numpy as np
import pytest

import app.gpu.limits as limits
from app.particles.bindings import SORT_SCAN_TILE
from app.particles.sort import exclusive_scan, scan_groups, scan_tiles


# 2048 and 2049: the last count one work group scans alone (ONE_GROUP_SCAN) and the first of three levels
@pytest.mark.parametrize("entries", [1, 2048, 2049, SORT_SCAN_TILE * 3, SORT_SCAN_TILE * 7 + 5])
def test_the_scan_on_a_2d_grid_is_numpys_exclusive_cumsum(ctx, monkeypatch, entries):
    from app.gpu.programs import ShaderLibrary

    monkeypatch.setattr(limits, "MAX_GROUPS", 3)
    gx, gy = scan_groups(entries)
    assert gx <= 3 and gx * gy >= scan_tiles(entries)
    values = np.random.default_rng(entries).integers(0, 1000, entries).astype(np.uint32)
    expected = np.concatenate([[0], np.cumsum(values, dtype=np.uint64)[:-1]]).astype(np.uint32)
    shaders = ShaderLibrary(ctx)
    # One word more than the values: a group past the last tile must not write there.
    buf = ctx.buffer(np.concatenate([values, [0xDEADBEEF]]).astype(np.uint32).tobytes())
    sums = ctx.buffer(np.full(scan_tiles(entries) + 1, 0xDEADBEEF, np.uint32).tobytes())
    try:
        exclusive_scan(ctx, shaders, buf, sums, entries)
        out = np.frombuffer(buf.read(), np.uint32)
        np.testing.assert_array_equal(out[:entries], expected)
        assert out[entries] == 0xDEADBEEF
        assert np.frombuffer(sums.read(), np.uint32)[-1] == 0xDEADBEEF
    finally:
        for obj in (buf, sums, shaders):
            obj.release()
