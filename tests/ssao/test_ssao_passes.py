"""SSAO pass on llvmpipe: every mode and path, odd sizes, extreme radii, the kernel mirror
and the pipeline integration (the error table: test_ssao_reference.py).

Tolerances (AO in [0, 1], R16F output, default scene at 160x96, 16 samples):
  raster vs compute, same mode:           max |diff| <= 2e-3 (same math, same fp16 store)
  interleaved vs full-res, radius 64 px:  mean |diff| <= 0.005, 99th percentile <= 0.08
  numpy mirror vs GPU at chosen pixels:   |diff| <= 3e-3 (fp32 vs fp64, then fp16)
"""
from __future__ import annotations

import moderngl
import numpy as np
import pytest

from app.passes.geometry import GeometryPass
from app.ssao.interface import layer_buffer_layout
from app.ssao.kernel import inside_image, kernel_texels, layer_size
from app.ssao.params import SsaoParams
from app.ssao.passes import BARRIER_LAYER_BUFFER, BARRIER_NEXT_STEP, BARRIER_OUTPUT, SsaoPass
from app.ssao.reference import ao_errors, read_ao, surface_mask, texture_to_array
from tests.conftest import small_settings

SIZE = (160, 96)
MODES = [(n, path) for n in (1, 2, 4) for path in ("raster", "compute")]


class Bench:
    """One G-buffer renderer and one SSAO pass for the module (shaders compile once)."""

    def __init__(self, ctx, scene):
        from app.renderer import Renderer

        ctx.detect_framebuffer(0).use()  # a framebuffer an earlier test released may still be bound
        self.ctx = ctx
        self.renderer = Renderer(ctx, scene, small_settings(scene, **{"render.size": SIZE}),
                                 pipeline=[GeometryPass], debug=True)
        self.ssao = SsaoPass(ctx, self.renderer.shaders)
        self.frame = None
        self.resize(SIZE)

    def resize(self, size):
        self.ctx.detect_framebuffer(0).use()  # the geometry pass releases its bound framebuffer
        self.renderer.settings["render.size"] = size
        self.frame = self.renderer.render()
        return self.frame

    def ao(self, **kw) -> np.ndarray:
        """AO, float32 (H, W) top row first."""
        return texture_to_array(self.ssao.run(self.frame, SsaoParams(**kw), timed=False))

    def release(self):
        self.ssao.release()
        self.renderer.release()


@pytest.fixture(scope="module")
def bench(gl_session, default_scene):
    b = Bench(gl_session, default_scene)
    yield b
    b.release()


@pytest.fixture
def sized(bench, ctx):
    yield bench
    bench.resize(SIZE)


def gl_rows(tex, components=1, dtype=np.float32):
    """A texture as stored, bottom row first (GL texel coordinates index it directly)."""
    w = tex.size[0]
    return np.frombuffer(tex.read(), dtype).reshape(-1, w, components)  # arrays: layers stacked


def world_to_pixel(frame, p):
    """GL texel coordinates of a world point, and its view depth."""
    clip = np.append(np.asarray(p, np.float32), 1.0) @ frame.camera.view_proj
    ndc = clip[:3] / clip[3]
    w, h = frame.size
    return int((ndc[0] * 0.5 + 0.5) * w), int((ndc[1] * 0.5 + 0.5) * h), float(clip[3])


def test_raster_and_compute_give_the_same_image(bench, ctx):
    for n in (1, 2, 4):
        raster = bench.ao(interleave=n, path="raster", radius_px=24.0)
        compute = bench.ao(interleave=n, path="compute", radius_px=24.0)
        assert np.abs(raster - compute).max() <= 2e-3, n


def test_modes_agree_at_large_radius(bench, ctx):
    mask = surface_mask(bench.frame)
    base = {tile: bench.ao(interleave=1, radius_px=64.0, jitter_tile=tile) for tile in (2, 4)}
    assert base[4].min() < 0.9  # there is occlusion to agree on
    for n, path in MODES[2:]:
        ao = bench.ao(interleave=n, path=path, radius_px=64.0)
        mean, p99 = ao_errors(ao, base[2 if n == 2 else 4], mask)
        assert mean <= 0.005 and p99 <= 0.08, (n, path, mean, p99)


@pytest.mark.parametrize("n,path", MODES)
def test_sky_is_unoccluded_and_creases_are_darker_than_open_ground(bench, ctx, default_scene, n, path):
    ao = bench.ao(interleave=n, path=path, radius_px=24.0)
    sky = ~surface_mask(bench.frame)
    assert sky.any() and np.all(ao[sky] == 1.0)
    frame, h = bench.frame, SIZE[1]
    box = default_scene.boxes[0]
    centre, half = np.array(box.center), np.array(box.size) / 2
    to_eye = frame.camera.eye - centre
    crease_ao, open_ao = [], []
    for axis in (0, 2):  # the two vertical faces the camera sees, where they meet the ground
        side = np.sign(to_eye[axis])
        p = centre.copy()
        p[axis] += side * (half[axis] + 0.08)
        p[1] = 0.0
        x, y, _ = world_to_pixel(frame, p)
        crease_ao.append(ao[h - 1 - y, x])
    for p in ((-1.5, 0.0, 5.0), (1.0, 0.0, 6.0)):
        x, y, _ = world_to_pixel(frame, p)
        open_ao.append(ao[h - 1 - y, x])
    assert max(crease_ao) < min(open_ao) - 0.05, (crease_ao, open_ao)
    assert min(open_ao) > 0.97


@pytest.mark.parametrize("size", [(97, 61), (1, 1), (5, 3)])
def test_odd_sizes_and_extreme_radii_give_valid_ao(sized, size):
    sized.resize(size)
    for n, path in MODES:
        for radius in (0.0, 0.4, 512.0):
            ao = sized.ao(interleave=n, path=path, radius_px=radius, samples=32)
            assert ao.shape == (size[1], size[0])
            assert np.all(np.isfinite(ao)) and ao.min() >= 0.0 and ao.max() <= 1.0
            if radius < 0.5:
                assert np.all(ao == 1.0)  # every sample rounds to the centre: nothing occludes


def test_edges_of_an_odd_size_match_the_baseline(sized):
    """97x61 with 4x4: the last layer column/row is partial; the edges must still agree."""
    sized.resize((97, 61))
    base = sized.ao(interleave=1, radius_px=48.0)
    for path in ("raster", "compute"):
        ao = sized.ao(interleave=4, path=path, radius_px=48.0)
        edges = np.concatenate([ao[:, -4:].ravel() - base[:, -4:].ravel(), ao[:4].ravel() - base[:4].ravel()])
        assert np.abs(edges).mean() < 0.02


def test_deinterleaved_depth_layers_hold_the_right_pixels(sized):
    sized.resize((97, 61))
    frame = sized.frame
    sized.ssao.run(frame, SsaoParams(interleave=4, path="raster"), timed=False)
    raster_layers = gl_rows(sized.ssao.depth_layers)
    sized.ssao.run(frame, SsaoParams(interleave=4, path="compute"), timed=False)
    compute_layers = gl_rows(sized.ssao.depth_layers)
    depth = gl_rows(frame["gbuffer.linear_depth"])[..., 0]
    lw, lh = 25, 16
    assert raster_layers.shape == (16 * lh, lw, 1)
    padded = np.zeros((lh * 4, lw * 4), np.float32)
    padded[:61, :97] = depth
    for k in range(16):
        a, b = k % 4, k // 4
        expect = padded[b::4, a::4]
        assert np.array_equal(raster_layers[k * lh:(k + 1) * lh, :, 0], expect), k
        assert np.array_equal(compute_layers[k * lh:(k + 1) * lh, :, 0], expect), k


@pytest.mark.parametrize("size", [(97, 61), (203, 131), (5, 3)])
def test_compute_steps_match_raster_with_partial_tiles(sized, size):
    """Sizes that are no multiple of the compute tiles (8x8 layer texels, 8N x 8N pixels): the
    compute deinterleave gives the raster layers exactly, the AO layers agree, and the compute
    interleave is an exact copy of the layers back to full resolution."""
    sized.resize(size)
    w, h = size
    for n in (2, 4):
        lw, lh = layer_size(size, n)
        got = {}
        for path in ("raster", "compute"):
            sized.ao(interleave=n, path=path, radius_px=24.0)
            got[path] = (gl_rows(sized.ssao.depth_layers)[..., 0].copy(),
                         gl_rows(sized.ssao.ao_layers, 1, np.float16)[..., 0].astype(np.float32),
                         gl_rows(sized.ssao.ao, 1, np.float16)[..., 0].copy())
        (depth_r, layers_r, ao_r), (depth_c, layers_c, ao_c) = got["raster"], got["compute"]
        assert np.array_equal(depth_r, depth_c), n
        assert np.abs(layers_r - layers_c).max() <= 2e-3, n
        layers = gl_rows(sized.ssao.ao_layers, 1, np.float16)[..., 0].reshape(n * n, lh, lw)
        y, x = np.mgrid[0:h, 0:w]
        assert np.array_equal(ao_c, layers[(x % n) + n * (y % n), y // n, x // n]), n
        assert np.abs(ao_r.astype(np.float32) - ao_c.astype(np.float32)).max() <= 2e-3, n


def test_compute_path_is_one_dispatch_per_step(bench, ctx, monkeypatch):
    """The interleaved compute path: 3 dispatches (all AO layers in one, layer = work group z)
    and a barrier after each, for texture fetches between steps."""
    runs, barriers = [], []
    run, barrier = moderngl.ComputeShader.run, moderngl.Context.memory_barrier
    monkeypatch.setattr(moderngl.ComputeShader, "run", lambda self, *g: (runs.append(g), run(self, *g))[1])
    monkeypatch.setattr(moderngl.Context, "memory_barrier",
                        lambda self, bits, *a: (barriers.append(bits), barrier(self, bits, *a))[1])
    bench.ao(interleave=4, path="compute", radius_px=24.0)
    lw, lh = layer_size(SIZE, 4)
    groups = (-(-lw // 8), -(-lh // 8))
    assert runs == [(*groups, 1), (*groups, 16), (*groups, 1)]
    assert barriers == [BARRIER_NEXT_STEP, BARRIER_NEXT_STEP, BARRIER_OUTPUT]


@pytest.mark.parametrize("size", [SIZE, (97, 61), (5, 3), (1, 1)])
def test_layer_buffer_fetch_gives_the_texture_fetch_image(sized, ctx, size):
    """ssao.layer_fetch=buffer (compute): the depth-layer buffer holds the array's texels, and
    the AO (layers and full-res) is bit-identical to layer_fetch=texture, samples off the
    image included; full-res and raster ignore the setting."""
    sized.resize(size)
    for n in (1, 2, 4):
        lw, lh = layer_size(size, n)
        for radius, samples in ((0.4, 16), (24.0, 16), (128.0, 12), (512.0, 32)):
            got = {}
            for fetch in ("texture", "buffer"):
                params = SsaoParams(interleave=n, path="compute", radius_px=radius, samples=samples, layer_fetch=fetch)
                assert params.layer_buffer == (n > 1 and fetch == "buffer")
                if params.layer_buffer:  # the buffer run must not read the array: poison it
                    texture_layers = gl_rows(sized.ssao.depth_layers)[..., 0].reshape(n * n, lh, lw).copy()
                    sized.ssao.depth_layers.write(np.full((n * n, lh, lw), np.nan, np.float32).tobytes())
                ao = gl_rows(sized.ssao.run(sized.frame, params, timed=False), 1, np.float16)[..., 0].copy()
                assert ctx.error == "GL_NO_ERROR", (n, radius, fetch)
                layers = gl_rows(sized.ssao.ao_layers, 1, np.float16)[..., 0].copy() if n > 1 else None
                got[fetch] = (ao, layers)
            assert np.array_equal(got["texture"][0], got["buffer"][0]), (n, radius)
            if n == 1:
                continue
            assert np.array_equal(got["texture"][1], got["buffer"][1]), (n, radius)
            pitch, rows = layer_buffer_layout(size, n)
            assert pitch % 32 == 0 and pitch >= lw and rows == lh
            buffer = np.frombuffer(sized.ssao.depth_layer_buffer.read(), np.float32).reshape(n * n, rows, pitch)
            assert np.array_equal(buffer[..., :lw], texture_layers), n
    raster = {f: sized.ao(interleave=4, path="raster", radius_px=24.0, layer_fetch=f) for f in ("texture", "buffer")}
    assert np.array_equal(raster["texture"], raster["buffer"])
    assert ctx.error == "GL_NO_ERROR"


def test_layer_buffer_step_barriers(bench, ctx, monkeypatch):
    """With the layer buffer the deinterleave ends in a storage-buffer barrier (the AO loads
    it), and a texture-fetch one too when it also wrote the normal layers (the AO fetches
    them); dispatches as with the texture; the depth-layer array is not published then."""
    runs, barriers = [], []
    run, barrier = moderngl.ComputeShader.run, moderngl.Context.memory_barrier
    monkeypatch.setattr(moderngl.ComputeShader, "run", lambda self, *g: (runs.append(g), run(self, *g))[1])
    monkeypatch.setattr(moderngl.Context, "memory_barrier",
                        lambda self, bits, *a: (barriers.append(bits), barrier(self, bits, *a))[1])
    lw, lh = layer_size(SIZE, 4)
    groups = (-(-lw // 8), -(-lh // 8))
    for normals, first in (("full", BARRIER_LAYER_BUFFER), ("layers", BARRIER_LAYER_BUFFER | BARRIER_NEXT_STEP)):
        runs.clear(), barriers.clear()
        bench.ao(interleave=4, path="compute", radius_px=24.0, layer_fetch="buffer", normal_fetch=normals)
        assert runs == [(*groups, 1), (*groups, 16), (*groups, 1)]
        assert barriers == [first, BARRIER_NEXT_STEP, BARRIER_OUTPUT], normals
    assert ctx.error == "GL_NO_ERROR"


def numpy_ao(frame, kernel, px, py, intensity=1.0):
    """shaders/ssao/ao.glsl in numpy (float64) for one pixel, on the read-back G-buffer."""
    w, h = frame.size
    depth = gl_rows(frame["gbuffer.linear_depth"])[..., 0].astype(np.float64)
    normal = gl_rows(frame["gbuffer.normal"], 4, np.float16)[..., :3].astype(np.float64)
    far = frame.camera.far
    inv_proj = 1.0 / np.array([frame.camera.proj[0, 0], frame.camera.proj[1, 1]], np.float64)

    def pos(x, y, z):
        ndc = (np.array([x, y], np.float64) + 0.5) / np.array([w, h]) * 2 - 1
        return np.array([*(ndc * inv_proj * z), -z])

    zc = depth[py, px]
    if not (0 < zc < far) or kernel.radius_px <= 0:
        return 1.0
    n = normal[py, px] @ frame.camera.view[:3, :3].astype(np.float64)
    n /= np.linalg.norm(n)
    c = pos(px, py, zc)
    r_world = kernel.radius_px * 2 * zc * inv_proj[1] / h
    texels = kernel_texels(kernel, px, py, frame.size)
    total, count = 0.0, 0
    for x, y in texels[inside_image(texels, frame.size)]:
        count += 1
        z = depth[y, x]
        if not (0 < z < far):
            continue
        v = pos(x, y, z) - c
        vv = v @ v
        cosine = (n @ v) / np.sqrt(max(vv, 1e-20))
        total += np.clip(cosine - 0.1, 0, 1) * np.clip(1 - vv / r_world ** 2, 0, 1)
    return 1.0 if count == 0 else float(np.clip(1 - intensity * 2 * total / count, 0, 1))


@pytest.mark.parametrize("n", [1, 2, 4])
def test_python_kernel_mirror_matches_the_gpu(bench, ctx, n):
    params = SsaoParams(interleave=n, path="raster", radius_px=20.0, samples=12, intensity=1.5)
    ao = gl_rows(bench.ssao.run(bench.frame, params, timed=False), 1, np.float16)[..., 0].astype(np.float64)
    kernel = params.kernel()
    occluded = np.argwhere((ao < 0.9) & (ao > 0.0))
    assert len(occluded) > 20
    rng = np.random.default_rng(n)
    picks = [tuple(p) for p in occluded[rng.choice(len(occluded), 12, replace=False)]]
    picks += [(0, 0), (SIZE[1] - 1, SIZE[0] - 1), (40, 77), (41, 78)]
    for y, x in picks:
        assert abs(numpy_ao(bench.frame, kernel, x, y, 1.5) - ao[y, x]) <= 3e-3, (x, y)


def test_blur_is_depth_aware_and_the_same_on_both_paths(bench, ctx):
    raw = bench.ao(interleave=4, radius_px=24.0)
    raster = bench.ao(interleave=4, radius_px=24.0, blur=True)
    compute = bench.ao(interleave=4, path="compute", radius_px=24.0, blur=True)
    assert np.abs(raster - compute).max() <= 2e-3
    assert np.all(np.isfinite(raster)) and 0.0 <= raster.min() and raster.max() <= 1.0
    sky = ~surface_mask(bench.frame)
    assert np.all(raster[sky] == 1.0)  # sky takes no AO from the surfaces next to it
    ground = surface_mask(bench.frame)
    rough = lambda a: np.abs(np.diff(a, axis=1))[ground[:, 1:] & ground[:, :-1]].mean()
    assert rough(raster) < 0.7 * rough(raw)


def test_in_the_pipeline(make_renderer, ctx, default_scene):
    ctx.detect_framebuffer(0).use()
    s = small_settings(default_scene, **{"render.size": (97, 61), "ssao.interleave": 4, "ssao.path": "compute",
                                         "ssao.radius_px": 24.0, "ssao.blur": True, "psm.mode": "off",
                                         "ssao.layer_fetch": "texture", "ssao.fused_interleave": False})
    r = make_renderer(default_scene, s)
    frame = r.render()
    assert "ssao" in frame.stats["passes_run"]
    ao = read_ao(frame)
    assert ao.shape == (61, 97) and ao.min() < 0.95 and ao.max() == 1.0
    assert frame["ssao.depth_layers"].layers == 16 and frame["ssao.ao_layers"].size == (25, 16, 16)
    assert {"ssao.deinterleave", "ssao.ao", "ssao.interleave", "ssao.blur"} <= set(r.timers.order)
    r.settings["ssao.layer_fetch"] = "buffer"
    frame = r.render()
    assert np.array_equal(read_ao(frame), ao)
    assert "ssao.depth_layers" not in frame.resources and frame["ssao.ao_layers"].size == (25, 16, 16)
    r.settings["ssao.layer_fetch"] = "texture"
    lit = r.read_color().astype(np.float64)
    assert frame.stats["ssao.jitter_tile"] == 4
    r.settings.update({"ssao.interleave": 2, "ssao.jitter_tile": 4})
    assert r.render().stats["ssao.jitter_tile"] == 2  # 2x2 layers hold one jitter cell only with a 2x2 tile
    r.settings["ssao.enabled"] = False
    frame = r.render()
    assert "ssao" not in frame.stats["passes_run"]
    assert np.all(read_ao(frame) == 1.0)
    assert r.read_color().astype(np.float64).mean() > lit.mean()  # AO darkened the ambient


@pytest.mark.parametrize("size", [(160, 96), (97, 61), (5, 3), (1, 1)])
def test_fused_interleave_gives_the_separate_steps_image(sized, ctx, size, monkeypatch):
    """ssao.fused_interleave (compute, 2x2/4x4): the AO step's stores go straight to the
    full-res pixels; the image is bit-identical to deinterleave + AO + interleave, in one
    dispatch fewer, and the AO layers are not published."""
    sized.resize(size)
    for n in (2, 4):
        for fetch in ("texture", "buffer"):
            for radius, samples in ((0.4, 16), (24.0, 16), (128.0, 12)):
                got = {}
                for fused in (False, True):
                    params = SsaoParams(interleave=n, path="compute", radius_px=radius, samples=samples,
                                        layer_fetch=fetch, fused_interleave=fused)
                    assert params.fused == fused
                    if fused:  # the separate run made the texture: no stale pixel may pass
                        sized.ssao.ao.write(np.full(size[::-1], np.nan, np.float16).tobytes())
                    got[fused] = gl_rows(sized.ssao.run(sized.frame, params, timed=False), 1, np.float16)[..., 0].copy()
                    assert ctx.error == "GL_NO_ERROR", (n, fetch, fused)
                assert np.isfinite(got[True]).all()
                assert np.array_equal(got[False], got[True]), (n, fetch, radius)
    # raster ignores it
    params = SsaoParams(interleave=4, path="raster", radius_px=24.0, fused_interleave=True)
    assert not params.fused
    runs = []
    run = moderngl.ComputeShader.run
    monkeypatch.setattr(moderngl.ComputeShader, "run", lambda self, *g: (runs.append(g), run(self, *g))[1])
    sized.ssao.run(sized.frame, SsaoParams(interleave=4, path="compute", radius_px=24.0, fused_interleave=True),
                   timed=False)
    assert len(runs) == 2 and runs[1][2] == 16  # deinterleave, AO over 16 layers; no interleave dispatch
    assert ctx.error == "GL_NO_ERROR"
