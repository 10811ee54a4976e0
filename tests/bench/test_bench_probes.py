"""The probes of the hardware's limits (app/bench/probes.py): the texture-rate probe fetches the
texels its addresses say (checked against numpy), so its rate counts real fetches."""
import numpy as np

from app.bench.probes import FETCH, fetch_hash, fetch_texels, texture_rate_probe


def test_fetch_hash_is_lowbias32():
    # lowbias32 (Wellons' 32-bit mix), worked with Python integers modulo 2^32.
    def reference(x):
        x ^= x >> 16
        x = (x * 0x7FEB352D) & 0xFFFFFFFF
        x ^= x >> 15
        x = (x * 0x846CA68B) & 0xFFFFFFFF
        return x ^ (x >> 16)

    xs = [0, 1, 2, 12345, 0xFFFFFFFF, 0x80000000]
    assert fetch_hash(np.array(xs, np.uint32)).tolist() == [reference(x) for x in xs]


def test_the_probe_fetches_what_its_addresses_say(ctx):
    size = (37, 23)  # not a multiple of the work group: edge threads must stay inside
    texels = np.random.default_rng(7).random((size[1], size[0])).astype(np.float32)
    rows = texture_rate_probe(ctx, [size], reps=2, warmup=1, texels=texels)
    assert [r["pattern"] for r in rows] == ["coherent", "scattered"]
    for r in rows:
        x, y = fetch_texels(size, r["pattern"] == "scattered")
        assert x.shape == (size[1], size[0], FETCH["FETCH_COUNT"])
        assert 0 <= x.min() and x.max() < size[0] and 0 <= y.min() and y.max() < size[1]
        want = texels.astype(np.float64)[y, x].sum(axis=2)
        np.testing.assert_allclose(r["sums"], want, rtol=1e-5, atol=1e-5)
        assert r["fetches"] == size[0] * size[1] * FETCH["FETCH_COUNT"]
    coherent, scattered = rows
    x, _ = fetch_texels(size, True)
    assert len(np.unique(x)) > size[0] // 2  # scattered really spreads over the row
