"""The CPU frame at its floor (issue 12, item 4; app/bench/cpu_profile.py): what the frame asks of
moderngl does not grow with the particle count, a frame identical to the last writes no uniform
block, and the GL-state caches behind that never show a stale image after a change."""
import numpy as np
import pytest

from app.bench.cpu_profile import frame_profile, gl_calls, gl_kind, profile_stats
from app.gpu.interface import BlockBuffer
from app.renderer import Renderer
from conftest import small_settings

# Small particles: llvmpipe then spends its time per particle, not per covered pixel.
TINY = {"render.size": (64, 36), "particles.radius": 0.002}


def _calls(ctx, scene, **overrides) -> dict:
    """moderngl calls of one steady frame (after one that compiles and allocates), and its
    Python function calls outside moderngl."""
    r = Renderer(ctx, scene, small_settings(scene, **TINY, **overrides), timers=False)
    try:
        r.render()
        ctx.finish()
        profile = frame_profile(r, ctx, 1)
    finally:
        r.release()
    assert ctx.error == "GL_NO_ERROR"
    return {**profile["gl_calls"], "python calls": profile["python_calls"]}


def test_the_moderngl_calls_of_a_frame_are_flat_in_the_particle_count(ctx, default_scene):
    # psm.voxelize=binned: the compute voxelization's workgroup per particle takes llvmpipe
    # seconds a frame at 1M; the binned path's calls depend on the count no more than its.
    small = _calls(ctx, default_scene, **{"particles.count": 8192, "psm.voxelize": "binned"})
    large = _calls(ctx, default_scene, **{"particles.count": 1_000_000, "psm.voxelize": "binned"})
    # The same calls, but for the sort's scans: at 8K particles each of its 2 radix passes scans
    # its histogram in one dispatch instead of three (app/particles/sort.py ONE_GROUP_SCAN;
    # tests/particles/test_particles_sort.py counts the sort alone), so 8K makes 4 dispatches and
    # 4 barriers fewer, and no more Python calls.
    python_small, python_large = small.pop("python calls"), large.pop("python calls")
    differ = {k: large.get(k, 0) - small.get(k, 0) for k in set(small) | set(large) if small.get(k) != large.get(k)}
    assert differ == {"ComputeShader.run": 4, "Context.memory_barrier": 4}
    assert python_small <= python_large
    # The sort's 7 and 11 dispatches are in them: the counts are real.
    assert small["ComputeShader.run"] >= 7 and large["ComputeShader.run"] >= 11


def test_the_default_frame_makes_as_many_calls_past_one_dispatch_row(ctx, default_scene):
    # 70K particles: past 65535 work groups in x (the compute voxelization's grid grows a row);
    # 20K: past the count whose sort scans in one dispatch (16K), as 70K is.
    assert _calls(ctx, default_scene, **{"particles.count": 20_000}) == _calls(
        ctx, default_scene, **{"particles.count": 70_000})


def test_a_frame_reads_nothing_back(ctx, default_scene):
    calls = _calls(ctx, default_scene)
    waits = {k: n for k, n in calls.items() if k.endswith((".read", ".read_into", ".finish", ".elapsed"))}
    assert waits == {}


def test_a_second_identical_frame_writes_no_uniform_block_bytes(make_renderer, default_scene, ctx):
    r = make_renderer(default_scene, small_settings(default_scene, **TINY))
    r.render()
    before = BlockBuffer.total_bytes_written
    r.render()
    assert BlockBuffer.total_bytes_written == before
    assert "Uniform.write" not in frame_profile(r, ctx, 1)["gl_calls"]  # nor a loose uniform
    r.settings["light.intensity"] = r.settings["light.intensity"] * 0.5  # a change is written
    r.render()
    assert BlockBuffer.total_bytes_written > before


def test_the_profile_counts_calls_from_psmlab_once(ctx):
    """A moderngl call made by psmlab is counted once, by its API name; moderngl's own inner
    calls (its Python layer into its C objects) are not counted again."""
    buf = ctx.buffer(reserve=64)
    tex = ctx.texture((4, 4), 1)
    try:
        class _Frame:
            def render(self):
                for _ in range(3):
                    buf.bind_to_storage_buffer(1)
                tex.use(2)
                ctx.memory_barrier(ctx.SHADER_STORAGE_BARRIER_BIT)

        calls = gl_calls(profile_stats(_Frame(), ctx, 2)[0], 1)
    finally:
        buf.release()
        tex.release()
    assert calls == {"Buffer.bind_to_storage_buffer": 3, "Context.memory_barrier": 1, "Texture.use": 1}
    assert gl_kind(("~", 0, "<method 'run' of 'mgl.ComputeShader' objects>")) == "mgl.ComputeShader.run"
    assert gl_kind(("/elsewhere/app/frame.py", 1, "step")) is None


# Settings changes that switch pipeline states, uniform blocks at a binding point (the PSM's
# GPU fit and the external map both bind the PsmVolume point), programs and targets.
CHANGES = [
    {"particles.resolution": "half"},
    {"psm.mode": "external"},
    {"ssao.path": "compute", "psm.voxelize": "raster"},
    {"psm.mode": "off", "ssao.enabled": False},
    {"particles.radius": 0.3},  # new particle bounds: the shadow map's cached light matrix is made again
    {"particles.expand": "vertex"},  # another program and an attribute-less VAO for the particle draw
]


@pytest.mark.parametrize("change", CHANGES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_a_changed_setting_gives_a_fresh_renderers_image(make_renderer, default_scene, change):
    """The caches (applied pipeline state, bound uniform blocks, VAOs, the sort's programs, the
    shadow map's light matrix) carry nothing stale across a change: the image equals a new
    renderer's bit for bit."""
    used = make_renderer(default_scene, small_settings(default_scene))
    for _ in range(2):
        used.render()
    used.settings.update(change)
    for _ in range(2):  # the second: with every cache warm for the new settings
        used.render()
    fresh = make_renderer(default_scene, small_settings(default_scene, **change))
    fresh.render()
    fresh.render()
    assert np.array_equal(used.read_color(), fresh.read_color())


def test_gl_state_set_outside_psmlab_between_frames_is_overridden(make_renderer, default_scene, ctx):
    """Between frames a window or UI may set GL state behind the caches' back; the next frame
    still renders what a fresh renderer does."""
    settings = small_settings(default_scene)
    used = make_renderer(default_scene, settings)
    used.render()
    ctx.enable(ctx.BLEND | ctx.CULL_FACE)
    ctx.blend_func = ctx.ONE, ctx.ONE
    stray = ctx.buffer(reserve=256)
    try:
        for binding in range(4, 11):  # over the PSM's, the light's and the particles' block points
            stray.bind_to_uniform_block(binding)
        used.render()
    finally:
        stray.release()
    fresh = make_renderer(default_scene, settings)
    fresh.render()
    assert np.array_equal(used.read_color(), fresh.read_color())


def test_the_layered_raster_ao_target_gives_the_per_layer_targets_bits(make_renderer, default_scene, ctx):
    """The raster AO step's 16 layer draws into one layered framebuffer (gl_Layer from the
    vertex shader, bound once) write what they write into one framebuffer per layer."""
    if "GL_ARB_shader_viewport_layer_array" not in ctx.extensions:
        pytest.skip("no ARB_shader_viewport_layer_array: the per-layer targets are the only path")
    settings = small_settings(default_scene, **{"ssao.path": "raster", "ssao.interleave": 4})
    images = []
    for layered in (True, False):
        r = make_renderer(default_scene, settings)
        r.pass_named("ssao").layered = layered
        frame = r.render()
        images.append((frame["ssao.ao_layers"].read(), frame["ao"].read(), r.read_color()))
    (layers, ao, color), (layers_each, ao_each, color_each) = images
    assert layers == layers_each and ao == ao_each and np.array_equal(color, color_each)
