"""The probes of the hardware's limits (app/bench/probes.py): the texture-rate probe fetches the
texels its addresses say (checked against numpy), so its rate counts real fetches; the
blend-rate probe blends every pixel the times it says (samples passed, and the image against
numpy's float16 repetition of the blend), so its rate counts real blends; the atomics probe adds
where its addresses say (the image against numpy's count), so its rate counts real atomics."""
import numpy as np

from app.bench.probes import (ATOMIC, ATOMIC_PATTERNS, BLEND, BLEND_PATTERNS, FETCH, atomic_addresses,
                              atomic_rate_probe, blend_rate_probe, blend_vertices, fetch_hash, fetch_texels,
                              texture_rate_probe)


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


def _over_float16(color, blends: int, toward_zero: bool) -> np.ndarray:
    """RGBA after ``blends`` "over" blends of ``color`` onto 0, each stored as float16 rounded
    to nearest (NVIDIA) or toward zero (llvmpipe's store)."""
    c, a = np.float32(color[:3]), np.float32(color[3])
    v = np.zeros(4, np.float32)
    for _ in range(blends):
        x = np.append(c * a + v[:3] * (1 - a), a * a + v[3] * (1 - a)).astype(np.float32)
        h = x.astype(np.float16).astype(np.float32)
        if toward_zero:
            h = np.where(np.abs(h) > np.abs(x), np.nextafter(x.astype(np.float16), np.float16(0)).astype(np.float32), h)
        v = h
    return v


def test_the_blend_probe_blends_every_pixel_its_layers_times(ctx):
    size = (45, 19)  # not a multiple of the quads: the last column and row of squares are clipped
    reps, warmup = 2, 1
    color = (0.8, 0.5, 0.2, 0.02)  # faint: 48 blends leave 0.98^48 = 38% of the way to go
    rows = blend_rate_probe(ctx, [size], reps=reps, warmup=warmup, readback=True, color=color)
    assert ctx.error == "GL_NO_ERROR"
    ctx.framebuffer([ctx.texture((4, 4), 4)]).release()  # nothing released is left bound for the next one
    assert ctx.error == "GL_NO_ERROR"
    assert [r["pattern"] for r in rows] == list(BLEND_PATTERNS)
    blends = (warmup + reps) * BLEND["BLEND_LAYERS"]
    for r in rows:
        assert r["pixels"] == size[0] * size[1] * BLEND["BLEND_LAYERS"]
        assert r["samples_passed"] == r["pixels"]  # each pixel once per layer, no more, no less
        img = r["image"]
        assert img.shape == (size[1], size[0], 4) and np.all(img == img[0, 0])  # every pixel alike
        # the image is that of ``blends`` blends under one of the two roundings, and one blend
        # more or less would be told apart under either
        off = {n: min(np.abs(img[0, 0] - _over_float16(color, n, tz)).max() for tz in (False, True))
               for n in (blends - 1, blends, blends + 1)}
        assert off[blends] <= 5e-4 and off[blends - 1] > 2e-3 and off[blends + 1] > 2e-3, off


def test_blend_vertices_in_closed_form():
    layers, side = BLEND["BLEND_LAYERS"], BLEND["BLEND_QUAD_PX"]
    assert blend_vertices((1920, 1080), "fullscreen") == 3 * layers
    assert blend_vertices((1920, 1080), "quads") == 6 * layers * (1920 // side) * -(-1080 // side)


def test_the_atomics_probe_adds_where_its_addresses_say(ctx):
    size, groups = (61, 53, 3), 5  # not a power of two: a 48x48 box has 14 x 6 places to go
    reps, warmup = 2, 1
    rows = atomic_rate_probe(ctx, [size], groups=groups, reps=reps, warmup=warmup, readback=True)
    assert ctx.error == "GL_NO_ERROR"
    assert [r["pattern"] for r in rows] == list(ATOMIC_PATTERNS)
    for r in rows:
        at = atomic_addresses(size, groups, r["pattern"] == "scattered")
        assert len(at) == r["adds"] == groups * ATOMIC["ATOMIC_BOX"] ** 2
        want = np.zeros(size[::-1], np.int64)
        np.add.at(want, (at[:, 2], at[:, 1], at[:, 0]), reps + warmup)
        np.testing.assert_array_equal(r["image"], want)
    boxes, scattered = (atomic_addresses(size, groups, s) for s in (False, True))
    assert len(np.unique(boxes[:, 2])) > 1 and len(np.unique(scattered[:, 2])) == size[2]
    # a box is contiguous texel rows: each of its ATOMIC_BOX rows one run of ATOMIC_BOX texels
    first = boxes[: ATOMIC["ATOMIC_BOX"] ** 2]
    assert len({tuple(p) for p in first}) == ATOMIC["ATOMIC_BOX"] ** 2
    assert np.ptp(first[:, 0]) == np.ptp(first[:, 1]) == ATOMIC["ATOMIC_BOX"] - 1
