"""Live changes and long runs (issue 7): random setting flips every frame, in any order, with
resizes and scene switches; no GL error, no NaN, outputs in range, no growth of GL objects or
memory. CI runs a reduced form; the full 10,000-frame soak is `pytest -m soak`."""
from __future__ import annotations

import sys

import numpy as np
import pytest

from app import SCENE_DIR
from app.scene import load_scene, scene_settings
from app.errors import SettingsError
from app.settings import SCHEMA, SCHEMA_BY_KEY

# Caps that keep llvmpipe fast; every other value of the schema is fair game.
CAPS = {"render.size": 96, "psm.resolution": 128, "psm.depth": 128, "fom.resolution": 128, "moments.resolution": 128,
        "particles.count": 3000,
        "render.shadow_map_size": 1024, "ssao.radius_px": 512, "render.frames": 1}
SKIP = {"render.frames", "psm.memory_budget_mb"}


def random_value(s, rng):
    cap = CAPS.get(s.key)
    if s.nullable and rng.random() < 0.2:
        return None
    if s.kind == "bool":
        return bool(rng.integers(2))
    if s.kind == "choice":
        choices = [c for c in s.choices if cap is None or not isinstance(c, int) or c <= cap]
        return choices[rng.integers(len(choices))]
    if s.kind == "size":
        # 0x0 is not a render size (the window skips rendering when minimized); 1x1 is.
        return (int(rng.integers(1, cap + 1)), int(rng.integers(1, cap + 1)))
    if s.kind == "vec3":
        v = rng.normal(size=3)
        if rng.random() < 0.3:  # straight down, straight up and along axes: the degenerate cases
            v = np.eye(3)[rng.integers(3)] * rng.choice([-1, 1])
        return tuple(float(x) for x in v)
    lo = s.lo if s.lo is not None else 0.0
    hi = min(s.hi if s.hi is not None else 1e3, cap if cap is not None else np.inf)
    if s.kind == "int":
        return int(rng.integers(int(lo), int(hi) + 1))
    return float(rng.choice([lo, hi, rng.uniform(lo, hi)]))


def flip_settings(renderer, rng, n_changes):
    s = renderer.settings.copy()
    keys = [k.key for k in SCHEMA if k.key not in SKIP]
    for _ in range(n_changes):
        key = keys[rng.integers(len(keys))]
        try:
            s.set(key, random_value(SCHEMA_BY_KEY[key], rng))
        except SettingsError:  # values allowed alone, not together (psm.coverage_tiles > psm.resolution)
            pass
    renderer.settings = s


def check_outputs(frame):
    tex = frame["color"]
    w, h = tex.size
    img = np.frombuffer(tex.read(), np.uint8)
    assert img.size == w * h * 4
    ao = frame["ao"]
    if ao.size == frame.size:
        a = np.frombuffer(ao.read(), {"f1": np.uint8, "f2": np.float16, "f4": np.float32}[ao.dtype]).astype(np.float32)
        if ao.dtype != "f1":
            assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0 + 1e-3
    hdr = frame["hdr"]
    hw, hh = hdr.size
    v = np.frombuffer(hdr.read(), np.float16).astype(np.float32)
    assert np.isfinite(v).all(), "NaN or Inf in the HDR image"


def soak(ctx, make_renderer, frames, seed=1234):
    rng = np.random.default_rng(seed)
    scenes = [load_scene(p) for p in sorted(SCENE_DIR.glob("*.toml"))]
    scene = scenes[0]
    s = scene_settings(scene)
    s.update({"render.size": (64, 40), "psm.resolution": 64, "psm.depth": 64, "particles.count": 1000,
              "render.shadow_map_size": 512})
    r = make_renderer(scene, s)
    for i in range(frames):
        if rng.random() < 0.5:
            flip_settings(r, rng, int(rng.integers(1, 4)))
        if rng.random() < 0.02 and len(scenes) > 1:
            r.set_scene(scenes[rng.integers(len(scenes))])
        frame = r.render(time=float(i) * 0.05)
        if i % 10 == 0:
            check_outputs(frame)
        assert ctx.error == "GL_NO_ERROR", f"GL error at frame {i} with {r.settings}"
    return r


def test_random_setting_flips_reduced(ctx, make_renderer):
    soak(ctx, make_renderer, frames=150)


def canonical_sweep(renderer, start):
    """Every value of every choice and bool key, one at a time, then ``start``: afterwards each
    pass holds the resources of the last configuration in this fixed order that used it, so
    the live GL objects no longer depend on what came before."""
    for s in SCHEMA:
        if s.kind in ("choice", "bool") and s.key not in SKIP:
            values = s.choices if s.kind == "choice" else (False, True)
            for v in values:
                if isinstance(v, int) and not isinstance(v, bool) and s.key in SMALL_CAPS and v > SMALL_CAPS[s.key]:
                    continue
                settings = start.copy()
                try:
                    settings.set(s.key, v)
                except SettingsError:  # refused beside start's other values (psm.coverage_tiles > psm.resolution)
                    continue
                renderer.settings = settings
                renderer.render()
    renderer.settings = start
    renderer.render()


SMALL_CAPS = {"render.size": 48, "psm.resolution": 64, "psm.depth": 64, "particles.count": 400,
              "render.shadow_map_size": 512}


def test_thousand_frames_of_flips_leave_gl_objects_and_memory_flat(ctx, make_renderer, monkeypatch):
    """Flip random settings for 2 x 500 frames, the same flips twice: the first run fills every
    bounded cache (program variants, timer query rings, VAOs per variant), so after the second
    (and the same fixed sweep) the live GL objects are exactly those after the first, and
    resident memory has not grown."""
    import gc

    from tests.gl_objects import GlObjectCounter, resident_bytes

    monkeypatch.setattr(sys.modules[__name__], "CAPS", {**CAPS, **SMALL_CAPS})
    counter = GlObjectCounter(ctx)
    r = soak(ctx, make_renderer, frames=10, seed=7)
    start = r.settings.copy()
    start.update({"render.size": (48, 30), "psm.resolution": 64, "psm.depth": 64, "particles.count": 400})

    def flips():
        rng = np.random.default_rng(11)
        for i in range(500):
            flip_settings(r, rng, int(rng.integers(1, 4)))
            r.render(time=i * 0.05)
            if i % 100 == 0:
                assert ctx.error == "GL_NO_ERROR"
        canonical_sweep(r, start)
        gc.collect()

    flips()
    objects_before, rss_before = counter.counts(), resident_bytes()
    flips()
    assert counter.counts() == objects_before
    growth_mb = (resident_bytes() - rss_before) / 2**20
    print(f"resident memory growth over the second 500 frames: {growth_mb:.1f} MiB")
    assert growth_mb < 32, f"resident memory grew by {growth_mb:.1f} MiB over 500 frames"


@pytest.mark.soak
def test_soak_10000_frames(ctx, make_renderer):
    soak(ctx, make_renderer, frames=10_000, seed=99)
