"""Per-layer normals (ssao.normal_fetch=layers), the AO step's work-group shape
(ssao.group_shape) and the sample order (ssao.sample_order), on llvmpipe.

Tolerances (AO in [0, 1], R16F output):
  normal layers vs the G-buffer's normals, as stored:     exact (the same RGBA16F values)
  octahedral layers (layers_oct), decoded in numpy:       <= 2e-4 rad from the G-buffer normal
  AO with normal layers vs with the full-res normals:     exact (the same inputs, the same math)
  AO with octahedral layers vs the full-res normals:      max <= 2e-3 (one or two fp16 steps
                                                          where a term crosses a clamp), mean <= 1e-4
  AO over work-group shapes:                              exact (each pixel's arithmetic is unchanged)
  AO over sample orders, vs the spiral order:             <= 1e-3 (the sum's rounding, then one
                                                          fp16 step: 2^-11 ~ 4.9e-4 near 1)
  raster vs compute:                                      <= 2e-3 (as test_ssao_passes.py)
"""
from __future__ import annotations

import numpy as np
import pytest

from app.ssao.kernel import SAMPLE_ORDERS, Kernel, layer_size
from app.ssao.params import SsaoParams
# The module's Bench and its fixtures (one G-buffer renderer and SSAO pass per module).
from tests.ssao.test_ssao_passes import SIZE, bench, gl_rows, sized  # noqa: F401

SIZES = [SIZE, (97, 61), (203, 131), (5, 3)]


def unpack_octahedral(words: np.ndarray) -> np.ndarray:
    """shaders/ssao/normal_pack.glsl's decode in numpy (float64): (..., 3), zero for 0x80008000."""
    lo = (words & 0xFFFF).astype(np.uint16).view(np.int16).astype(np.float64)
    hi = (words >> 16).astype(np.uint16).view(np.int16).astype(np.float64)
    e = np.clip(np.stack([lo, hi], -1) / 32767.0, -1.0, 1.0)
    n = np.concatenate([e, 1.0 - np.abs(e).sum(-1, keepdims=True)], -1)
    t = np.maximum(-n[..., 2:], 0.0)
    n[..., :2] -= t * np.where(n[..., :2] >= 0.0, 1.0, -1.0)
    n[words == 0x80008000] = 0.0
    return n


def _ao(bench, **kw) -> np.ndarray:
    return gl_rows(bench.ssao.run(bench.frame, SsaoParams(**kw), timed=False), 1, np.float16)[..., 0].astype(np.float32)


@pytest.mark.parametrize("size", SIZES)
def test_normal_layers_hold_the_gbuffer_normals_of_their_pixels(sized, ctx, size):
    sized.resize(size)
    w, h = size
    normal = gl_rows(sized.frame["gbuffer.normal"], 4, np.float16)  # (H, W, 4), GL rows
    for n in (2, 4):
        lw, lh = layer_size(size, n)
        padded = np.zeros((lh * n, lw * n, 4), np.float16)
        padded[:h, :w] = normal
        for path in ("raster", "compute"):
            sized.ao(interleave=n, path=path, radius_px=24.0)
            assert ctx.error == "GL_NO_ERROR", (n, path)
            layers = gl_rows(sized.ssao.normal_layers, 4, np.float16).reshape(n * n, lh, lw, 4)
            for k in range(n * n):
                a, b = k % n, k // n
                assert np.array_equal(layers[k], padded[b::n, a::n]), (n, path, k)
            sized.ao(interleave=n, path=path, radius_px=24.0, normal_fetch="layers_oct")
            assert ctx.error == "GL_NO_ERROR", (n, path)
            words = gl_rows(sized.ssao.normal_layers, 1, np.uint32)[..., 0].reshape(n * n, lh, lw)
            for k in range(n * n):
                a, b = k % n, k // n
                want = padded[b::n, a::n, :3].astype(np.float64)
                got = unpack_octahedral(words[k])
                none = ~(np.abs(want).sum(axis=-1) > 1e-12)
                assert np.array_equal(np.abs(got).sum(axis=-1) == 0, none), (n, path, k)
                cos = (got * want).sum(-1)[~none] / (np.linalg.norm(got, axis=-1) * np.linalg.norm(want, axis=-1))[~none]
                assert np.all(np.arccos(np.clip(cos, -1, 1)) <= 2e-4), (n, path, k)


@pytest.mark.parametrize("size", SIZES)
def test_layer_normals_give_the_full_res_normal_image(sized, ctx, size):
    """The acceptance of issue 14 item 2: the AO with each layer's own normals equals the AO with
    the full-res normal fetch, on both paths, 2x2 and 4x4, separate and fused, odd sizes."""
    sized.resize(size)
    for n in (2, 4):
        for path, fused in (("raster", False), ("compute", False), ("compute", True)):
            for radius in (24.0, 128.0):
                got = {f: _ao(sized, interleave=n, path=path, radius_px=radius, fused_interleave=fused, normal_fetch=f)
                       for f in ("full", "layers", "layers_oct")}
                assert ctx.error == "GL_NO_ERROR", (n, path)
                assert np.array_equal(got["full"], got["layers"]), (size, n, path, fused, radius)
                diff = np.abs(got["layers_oct"] - got["full"])
                assert diff.max() <= 2e-3 and diff.mean() <= 1e-4, (size, n, path, fused, radius, diff.max())
        raster = _ao(sized, interleave=n, path="raster", radius_px=24.0)
        compute = _ao(sized, interleave=n, path="compute", radius_px=24.0)
        assert np.abs(raster - compute).max() <= 2e-3, n


def test_the_layer_ao_step_reads_nothing_full_res(bench, ctx):
    """With normal layers the interleaved AO program has no full-res sampler left: its only
    textures are the depth and normal layers (the layer buffer: the normal layers only)."""
    for path, fetch, normals in (("raster", "texture", "layers"), ("raster", "texture", "layers_oct"),
                                 ("compute", "texture", "layers"), ("compute", "buffer", "layers"),
                                 ("compute", "buffer", "layers_oct")):
        params = SsaoParams(interleave=4, path=path, radius_px=24.0, layer_fetch=fetch, normal_fetch=normals)
        bench.ssao.run(bench.frame, params, timed=False)
        defines = bench.ssao.ao_defines(params)
        assert defines["SSAO_LAYER_NORMALS"] == 1
        program = bench.ssao._program("ssao/ao_main.glsl", params.compute, **defines).program
        names = set(program)
        assert "u_normal" not in names and "u_depth" not in names, (path, fetch, names)
        assert "u_normal_layers" in names
        assert ("u_depth_layers" in names) == (not params.layer_buffer)
    assert ctx.error == "GL_NO_ERROR"


@pytest.mark.parametrize("size", [SIZE, (97, 61)])
def test_every_group_shape_gives_the_same_image(sized, ctx, size):
    sized.resize(size)
    for n in (1, 2, 4):
        base = _ao(sized, interleave=n, path="compute", radius_px=32.0)
        for shape in ("8x4", "16x4", "16x8", "32x2", "32x4"):
            for fused in ((False, True) if n > 1 else (False,)):
                ao = _ao(sized, interleave=n, path="compute", radius_px=32.0, group_shape=shape, fused_interleave=fused)
                assert ctx.error == "GL_NO_ERROR", (n, shape)
                assert np.array_equal(ao, base), (n, shape, fused)


def test_sample_orders_reorder_the_same_samples():
    for n in (1, 2, 4):
        spiral = Kernel.for_mode(16, 96.0, n).offset_table()
        for order in SAMPLE_ORDERS[1:]:
            table = Kernel.for_mode(16, 96.0, n, order=order).offset_table()
            assert not np.array_equal(table, spiral), (n, order)
            for cell in range(len(table)):  # each cell: a permutation of its own samples
                assert sorted(map(tuple, table[cell])) == sorted(map(tuple, spiral[cell]))
        rows = Kernel.for_mode(16, 96.0, n, order="rows").offset_table()
        assert all(np.all(np.diff(r[:, 1]) >= 0) for r in rows)
        angle = Kernel.for_mode(16, 96.0, n, order="angle").offset_table()
        assert all(np.all(np.diff(np.arctan2(a[:, 1], a[:, 0])) >= 0) for a in angle)


def test_sample_orders_give_the_same_ao_within_rounding(bench, ctx):
    for n in (1, 2, 4):
        spiral = _ao(bench, interleave=n, path="compute", radius_px=48.0)
        assert spiral.min() < 0.9
        for order in SAMPLE_ORDERS[1:]:
            for path in ("raster", "compute"):
                ao = _ao(bench, interleave=n, path=path, radius_px=48.0, sample_order=order)
                assert ctx.error == "GL_NO_ERROR", (n, order, path)
                assert np.abs(ao - spiral).max() <= (1e-3 if path == "compute" else 2e-3), (n, order, path)
