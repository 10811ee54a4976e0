"""Issue 7, live changes: making and releasing a Renderer over and over, with random settings,
leaves no GL object behind and does not grow the process memory."""
from __future__ import annotations

import gc

import numpy as np

from tests.conftest import small_settings
from tests.gl_objects import GlObjectCounter, resident_bytes

# Choices kept small for llvmpipe; each cycle draws a few of these.
VARIANTS = {
    "render.size": [(64, 40), (48, 48), (80, 36)],
    "psm.mode": ["psm", "external", "off"],
    "psm.resolution": [32, 64],
    "psm.depth": [16, 32, 64],
    "psm.format": ["rgba8", "optical_depth"],
    "psm.coverage": [True, False],
    "ssao.enabled": [True, False],
    "ssao.interleave": [1, 2, 4],
    "ssao.path": ["raster", "compute"],
    "ssao.samples": [4, 8],
    "particles.count": [0, 300, 1000],
}


def random_settings(scene, rng):
    s = small_settings(scene)
    s.update({"render.size": (64, 40), "particles.count": 500, "psm.resolution": 32, "psm.depth": 32})
    keys = list(VARIANTS)
    for key in rng.choice(keys, size=4, replace=False):
        options = VARIANTS[key]
        s.set(key, options[rng.integers(len(options))])
    return s


def test_counter_sees_objects_come_and_go(ctx):
    counter = GlObjectCounter(ctx)
    before = counter.counts()
    tex = ctx.texture((4, 4), 4)
    buf = ctx.buffer(reserve=64)
    fbo = ctx.framebuffer([tex])
    during = counter.counts()
    assert during["texture"] == before["texture"] + 1
    assert during["buffer"] == before["buffer"] + 1
    assert during["framebuffer"] == before["framebuffer"] + 1
    fbo.release()
    buf.release()
    tex.release()
    assert counter.counts() == before


def test_renderer_made_and_released_20_times_leaks_no_gl_object_nor_memory(ctx, default_scene):
    from app.renderer import Renderer

    rng = np.random.default_rng(2024)
    counter = GlObjectCounter(ctx)

    def cycle():
        r = Renderer(ctx, default_scene, random_settings(default_scene, rng), debug=True)
        try:
            frame = r.render()
            img = np.frombuffer(frame["color"].read(), np.uint8)
            assert img.any(), "the frame is black"
            r.settings = random_settings(default_scene, rng)  # a live change on the same renderer
            r.render()
        finally:
            r.release()
        assert ctx.error == "GL_NO_ERROR"

    # Warm-up: one renderer through every variant, so the per-context pool of timer queries
    # (moderngl queries cannot be freed, so they are reused) holds a ring for every GPU timer
    # scope any configuration opens; then driver caches and allocations settle.
    r = Renderer(ctx, default_scene, random_settings(default_scene, rng), debug=True)
    try:
        for key, options in VARIANTS.items():
            for value in options:
                s = r.settings.copy()
                s.set(key, value)
                r.settings = s
                r.render()
    finally:
        r.release()
    for _ in range(3):
        cycle()
    gc.collect()
    objects_before, rss_before = counter.counts(), resident_bytes()
    for _ in range(20):
        cycle()
    gc.collect()
    objects_after, rss_after = counter.counts(), resident_bytes()
    assert objects_after == objects_before
    growth_mb = (rss_after - rss_before) / 2**20
    assert growth_mb < 24, f"resident memory grew by {growth_mb:.1f} MiB over 20 renderers"
