"""The fill-rate tables (app/bench/fill_rate.py) from a hand-made results document: the
particle draws' samples per second set beside the blend-rate probe of their size, the other
raster steps shown alone, every figure worked by hand."""
from __future__ import annotations

from conftest import small_settings
from app.bench.fill_rate import fill_rate_tables
from app.bench.measure import counted_samples


def _stats(ms):
    return {"median_ms": ms, "p10_ms": ms, "p90_ms": ms, "n": 5}


def _doc():
    probe = [{"size": [1920, 1080], "pattern": "fullscreen", "g_pixels_per_s": 100.0, **_stats(0.3318)},
             {"size": [1920, 1080], "pattern": "quads", "g_pixels_per_s": 50.0, **_stats(0.6636)},
             {"size": [1920, 1200], "pattern": "fullscreen", "g_pixels_per_s": 80.0, **_stats(0.4608)}]
    particles = {"suite": "particles", "label": "8K at 1920x1200", "settings": {"render.size": [1920, 1200]},
                 "scopes": {"particles.draw": _stats(2.0), "particles.sort": _stats(0.1)}, "totals": {},
                 "samples": {"particles.draw": 46_080_000}}  # 20 per pixel
    frame = {"suite": "frame", "label": "frame 1M at 1920x1080", "settings": {"render.size": [1920, 1080]},
             "scopes": {"particles.draw": _stats(1.0), "geometry": _stats(0.5), "composite": _stats(0.1)},
             "totals": {}, "samples": {"particles.draw": 4_147_200, "geometry": 2_073_600, "composite": 2_073_600}}
    psm = {"suite": "psm", "label": "psm raster", "settings": {"render.size": [320, 200]},
           "scopes": {"psm.voxelize": _stats(0.2)}, "totals": {}, "samples": {"psm.voxelize": 1000}}
    return {"blend_rate": probe, "configs": [psm, particles, frame]}


def test_particle_draws_against_the_probe_of_their_size():
    lines = fill_rate_tables(_doc())
    text = "\n".join(lines)
    assert "| 1920x1080 | fullscreen | 0.332 [0.332–0.332] | 100 |" in text
    # 46.08M samples in 2 ms = 23.04 G/s, against the 1920x1200 probe's 80: 29%
    assert "| 8K at 1920x1200 | particles.draw | 46.08 | 20 | 2.000 | 23.04 | 29% |" in text
    # 4.1472M in 1 ms = 4.147 G/s against the 1920x1080 probe's 100: 4%
    assert "| frame 1M at 1920x1080 | particles.draw | 4.147 | 2 | 1.000 | 4.147 | 4% |" in text
    # the G-buffer and the composite: rates alone, no share of a blend probe
    assert "| frame 1M at 1920x1080 | geometry | 2.074 | 1 | 0.500 | 4.147 | — |" in text
    assert "| frame 1M at 1920x1080 | composite | 2.074 | 1 | 0.100 | 20.74 | — |" in text
    assert "psm raster" not in text  # the PSM suite's raster voxelization is not a particle fill


def test_no_probe_no_table():
    doc = _doc()
    doc["blend_rate"] = []
    assert fill_rate_tables(doc) == []
    doc = _doc()
    for c in doc["configs"]:
        c.pop("samples")
    assert "Raster steps by samples" not in "\n".join(fill_rate_tables(doc))  # the probe alone


def test_a_counted_frame_counts_each_raster_step(ctx, make_renderer, default_scene):
    """counted_samples on a real frame: the full-screen fragment passes write each pixel once
    (W x H), their compute paths and the compute steps write no sample, the shadow map at
    most its texels; the renderer gets its own timers back, which count nothing."""
    w, h = 64, 40
    s = small_settings(default_scene, **{"render.size": (w, h), "render.shadow_map_size": 512,
                                         # the paths this test names (whatever auto takes on this GPU)
                                         "psm.voxelize": "compute", "ssao.path": "compute", "particles.blend": "raster",
                                         "particles.resolution": "full", "render.gbuffer_path": "fragment",
                                         "render.composite_path": "fragment", "render.output_path": "fragment"})
    r = make_renderer(default_scene, s)
    plain = r.timers
    counts = counted_samples(r)
    assert ctx.error == "GL_NO_ERROR"
    assert counts["composite"] == counts["output"] == w * h
    assert 0 < counts["geometry"] <= 2 * w * h and 0 < counts["shadow_map"] <= 512 * 512
    assert counts["particles.draw"] > 0
    assert not any(k.startswith(("psm.", "ssao.", "particles.sort", "simulate")) for k in counts)  # compute
    assert r.timers is plain and not plain.count_samples
    s2 = s.copy()
    s2.update({"render.composite_path": "compute", "render.output_path": "compute"})
    r.settings = s2
    counts = counted_samples(r)
    assert "composite" not in counts and "output" not in counts and counts["geometry"] > 0
