"""psm.map_accumulate=binned (app/shadows/depth_map_binned.py, shaders/shadows/depth_map/binned.comp):
the 2D depth-function maps (FOM, moments) summed in compute against the float64 models of
their channels (tests/depth_map_model.py, app/shadows/moments/reconstruction.py) and against
the raster splat; bit-identical under any particle order; the shared list of large particles;
the extremes; float16 rounded once; the bins' memory and their refusal."""
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from app.errors import GpuError
from app.shadows.depth_map import map_bytes
from app.shadows.fom.technique import DEPTH_MARGIN
from app.shadows.moments import reconstruction as rec
from app.shadows.psm.constants import BIN_TILE
from app.shadows.sampling import sample_points

from depth_map_model import assert_sound, fom_channels, ray_points, texel_taus, run_map, path_runner  # noqa: F401 (a fixture)
from shadow_frames import LIGHT, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)

BINNED = {"psm__map_accumulate": "binned"}
# (mode, settings, float64 model of the channels or None)
VARIANTS = {
    "fom K=1": ("fom", {"fom__coefficients": 1, "fom__window": "none"}, lambda t, d: fom_channels(t, d, 1, DEPTH_MARGIN)),
    "fom K=8": ("fom", {"fom__coefficients": 8, "fom__window": "hanning"}, lambda t, d: fom_channels(t, d, 8, DEPTH_MARGIN)),
    "moments power 4": ("moments", {}, lambda t, d: rec.map_channels(t, d, "power", 4)),
    "moments power 8": ("moments", {"moments__count": 8}, lambda t, d: rec.map_channels(t, d, "power", 8)),
    "moments trigonometric 8": ("moments", {"moments__basis": "trigonometric", "moments__count": 8},
                                lambda t, d: rec.map_channels(t, d, "trigonometric", 8)),
    # the quantization transform is linear in the moments: binned sums its values at tau = 1 times tau
    "moments power 4 quantized": ("moments", {"moments__quantize": True}, None),
}


def channels(path_runner, particles, mode, kw, path):
    return run_map(path_runner, mode, particles, LIGHT, **kw, psm__map_accumulate=path)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_binned_map_matches_the_float64_model_and_the_raster_splat(path_runner, name):
    mode, kw, model = VARIANTS[name]
    p = cloud(40, seed=4, alpha=0.35, radius=0.9, spread=(1.2, 0.8, 1.2))
    frame, binned = channels(path_runner, p, mode, kw, "binned")
    assert path_runner.ctx.error == "GL_NO_ERROR"
    tau, depth = texel_taus(p, frame["psm.volume"], 32)  # before the next frame's fit
    _, raster = channels(path_runner, p, mode, kw, "raster")
    scale = max(1.0, np.abs(raster).max())
    assert binned.shape == raster.shape and np.abs(binned - raster).max() < 2e-5 * scale, name
    if model is not None:
        want = model(tau, depth)
        # 2^-40 fixed point and float32 values at tau = 1: as close to float64 as the raster splat
        assert np.abs(binned - want).max() < 1e-5 * max(1.0, np.abs(want).max()), name


def test_reversed_particle_order_gives_a_bit_identical_map(path_runner):
    """Integer sums: unlike float blending (a few ulps apart, tests/shadows/fom/), not one bit moves."""
    p = cloud(3000, seed=7, alpha=0.3)
    _, a = channels(path_runner, p, "fom", {"fom__coefficients": 8}, "binned")
    rev = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    _, b = channels(path_runner, rev, "fom", {"fom__coefficients": 8}, "binned")
    assert np.array_equal(a, b) and np.abs(a).max() > 1.0


def test_large_particles_through_the_shared_list(path_runner):
    """8,000 particles over a 32² map: 4 bin entries a particle (BIN_SPLIT_MIN), so the large
    ones go to the shared list every tile reads; the sums stay the model's."""
    p = cloud(8000, seed=3, alpha=0.02, radius=1.5, spread=(1.5, 1.0, 1.5))
    frame, binned = channels(path_runner, p, "moments", {}, "binned")
    plan = path_runner.pass_.technique.map.binned.bins.plan
    tiles = -(-32 // BIN_TILE)
    assert plan.tiles == tiles and plan.split < tiles * tiles  # some particles cannot be binned tile by tile
    tau, depth = texel_taus(p, frame["psm.volume"], 32)
    want = rec.map_channels(tau, depth, "power", 4)
    assert np.abs(binned - want).max() < 1e-5 * np.abs(want).max()


@pytest.mark.parametrize("alpha", [0.0, 1e-6, 1.0])
def test_sound_for_every_alpha(path_runner, alpha):
    p = cloud(300, seed=5, alpha=alpha, radius=0.5)
    frame, ch = channels(path_runner, p, "fom", {"fom__coefficients": 8, "fom__window": "none"}, "binned")
    pts, _ = ray_points(frame["psm.volume"], (0.5, 0.5))
    t = sample_points(frame, np.concatenate([pts, p.position.astype(np.float64)]))
    assert_sound(ch, t)
    tau, depth = texel_taus(p, frame["psm.volume"], 32)
    want = fom_channels(tau, depth, 8, DEPTH_MARGIN)
    if alpha == 0.0:
        assert not ch.any() and (t == 1.0).all()
    else:  # 1e-6: tau ~ 1e-6 a particle, 1.1M units of 2^-40; 1: capped at 16
        assert np.abs(ch - want).max() < 1e-5 * max(np.abs(want).max(), 1e-3), alpha


def test_a_single_particle(path_runner):
    """Its disc's texels and optical depth are the model's; its depth is the volume's middle,
    where the GPU fit puts it (the read-back volume places it 1e-3 off in float64, so the
    moments are held to the raster splat's, which reads the same fit)."""
    p = make_particles([[0.0, 3.0, 0.0]], radius=0.8, alpha=0.5)
    frame, ch = channels(path_runner, p, "moments", {"moments__count": 8}, "binned")
    tau, _ = texel_taus(p, frame["psm.volume"], 32)
    _, raster = channels(path_runner, p, "moments", {"moments__count": 8}, "raster")
    assert np.count_nonzero(ch[0]) == np.count_nonzero(tau[..., 0]) > 0
    assert np.abs(ch[0] - tau[..., 0]).max() < 1e-6 and np.abs(ch - raster).max() < 1e-6


def test_float16_is_rounded_once(path_runner):
    """The raster splat blends in float16 at every particle; the binned path converts its exact
    sum once, so each texel is within one float16 step of the float32 map (an image store's
    conversion may round towards zero: llvmpipe's does)."""
    p = cloud(2000, seed=9, alpha=0.2, radius=0.6)
    kw = {"moments__precision": "float16", "moments__bias": 5e-5}
    _, exact = channels(path_runner, p, "moments", {**kw, "moments__precision": "float32"}, "binned")
    _, binned = channels(path_runner, p, "moments", kw, "binned")
    _, raster = channels(path_runner, p, "moments", kw, "raster")
    step = np.spacing(np.abs(exact).astype(np.float16)).astype(np.float64)  # one float16 step at each value
    assert (np.abs(binned - exact) <= step + 1e-6 * np.abs(exact).max()).all()
    assert (np.abs(raster - exact) > 10 * step).any()  # what blending in float16 costs


def test_memory_counts_the_bins_and_the_raster_path_frees_them(path_runner):
    p = cloud(500, seed=2)
    channels(path_runner, p, "fom", {"fom__coefficients": 4}, "binned")
    technique = path_runner.pass_.technique
    plan = technique.map.binned.bins.plan
    # counts, cursors (a number per bin), offsets (bins + 1) and the entries, 4 bytes each
    bins = 4 * (3 * (plan.tiles ** 2 + 1) + 1 + plan.capacity)
    assert technique.memory_bytes() == map_bytes(32, 9, "f4") + bins
    channels(path_runner, p, "fom", {"fom__coefficients": 4}, "raster")
    assert technique.memory_bytes() == map_bytes(32, 9, "f4") and technique.map.binned.bins is None


def test_bins_over_the_memory_budget_are_refused_by_name(path_runner):
    p = cloud(200_000, seed=1, radius=0.05)
    with pytest.raises(GpuError, match=r"psm.map_accumulate=binned .* bin entries for 200000 particles.*psm.memory_budget_mb=1"):
        channels(path_runner, p, "fom", {"fom__coefficients": 1, "psm__memory_budget_mb": 1}, "binned")


FIXED_SOURCE = (Path(__file__).resolve().parents[2] / "shaders/shadows/depth_map/fixed.glsl").read_text()
FIXED_PROBE = """#version 450 core
layout(local_size_x = 1) in;
layout(std430, binding = 0) readonly buffer In { float x[]; };
layout(std430, binding = 1) writeonly buffer Out { uvec4 r[]; };
uniform int u_n;
""" + FIXED_SOURCE + """
void main() {
    int hi = 0; uint lo = 0u;
    uint row = gl_GlobalInvocationID.x;
    for (int k = 0; k < u_n; ++k) fixed_add(hi, lo, x[row * uint(u_n) + uint(k)]);
    r[row] = uvec4(uint(hi), lo, floatBitsToUint(fixed_value(hi, lo)), 0u);
}
"""


def _fixed_sums(rows: np.ndarray) -> tuple[list[int], list[float]]:
    """Each row summed as the probe must: every x as sign(x) floor(|x| 2^40) (exact rationals), a
    64-bit signed sum saturating at its ends; and its value in units of 1."""
    low, high = -(1 << 63), (1 << 63) - 1
    sums = []
    for row in rows:
        s = 0
        for x in row.astype(np.float64):
            q = Fraction(abs(float(x))) * (1 << 40)
            s += (1 if x >= 0 else -1) * (q.numerator // q.denominator)
            s = min(max(s, low), high)
        sums.append(s)
    return sums, [s / float(1 << 40) for s in sums]


def test_fixed_point_sums_are_numpys_int64_sums_and_saturate(ctx):
    rng = np.random.default_rng(5)
    n = 64
    rows = np.stack([
        rng.normal(0, 1, n),                          # signs mixed: borrows and carries across the words
        rng.normal(0, 1e-3, n),                       # small values (|x| 2^40 still millions of units)
        np.full(n, 1e-13),                            # below one unit each: every one dropped
        np.full(n, -(2.0 ** -40) * 3.5),              # 3 units each, negative
        np.concatenate([np.full(n // 2, 8e6), np.full(n // 2, -1.0)]),  # saturates at 2^63 - 1, then down
        np.concatenate([np.full(n // 2, -8e6), np.full(n // 2, 0.0)]),  # saturates at -2^63
        rng.uniform(0, 16, n) * rng.choice([-1, 1], n),  # one particle's tau times a bounded value
    ]).astype(np.float32)
    prog = ctx.compute_shader(FIXED_PROBE)
    src = ctx.buffer(rows.tobytes())
    out = ctx.buffer(reserve=16 * len(rows))
    try:
        prog["u_n"].value = n
        src.bind_to_storage_buffer(0)
        out.bind_to_storage_buffer(1)
        prog.run(len(rows))
        ctx.memory_barrier(ctx.BUFFER_UPDATE_BARRIER_BIT)
        got = np.frombuffer(out.read(), np.uint32).reshape(-1, 4)
        assert ctx.error == "GL_NO_ERROR"
    finally:
        for o in (prog, src, out):
            o.release()
    sums, values = _fixed_sums(rows)
    words = [(int(np.int32(np.uint32(h))) << 32) | int(l) for h, l in got[:, :2]]
    assert words == sums
    assert sums[2] == 0 and sums[4] < (1 << 63) - 1 and sums[5] == -(1 << 63)
    value = got[:, 2].view(np.float32).astype(np.float64)
    assert np.allclose(value, values, rtol=1e-6, atol=1e-9), (value, values)
