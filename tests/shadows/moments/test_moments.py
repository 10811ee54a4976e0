"""Moment-based transmittance maps (psm.mode=moments, app/shadows/moments/) on llvmpipe: the
map and the Hamburger 4-moment bound against float64 models (tests/depth_map_model.py) and the
exact reference, the extremes, order independence, both precisions, and the light leaking they
are known for, measured."""
import numpy as np
import pytest

from app.reference.transmittance import reference_transmittance
from app.shadows.moments.technique import MomentsTechnique
from app.shadows.sampling import sample_points

from depth_map_model import (BuildMemory, assert_sound, layers_leak, moments_channels, moments_transmittance, ray_points,
                             texel_points, texel_taus, run_map, runner)  # noqa: F401 (runner: a fixture)
from shadow_frames import LIGHT, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)


def run(runner, particles, light=LIGHT, **kw):
    return run_map(runner, "moments", particles, light, **kw)


@pytest.mark.parametrize("overestimation", [0.0, 0.25, 1.0])
def test_map_and_bound_match_the_float64_model(runner, overestimation):
    p = cloud(40, seed=4, alpha=0.35, radius=0.9, spread=(1.2, 0.8, 1.2))
    bias = 5e-7
    frame, ch = run(runner, p, moments__overestimation=overestimation, moments__bias=bias)
    vol = frame["psm.volume"]
    tau, depth = texel_taus(p, vol, 32)
    want = moments_channels(tau, depth)
    assert ch.shape == (5, 32, 32)
    assert np.abs(ch - want).max() < 1e-4 * max(1.0, np.abs(want).max())
    texels = [(16, 16), (10, 20), (20, 9)]
    depths = [0.05, 0.3, 0.5, 0.77, 0.99]
    t = sample_points(frame, texel_points(vol, 32, texels, depths))
    expect = [moments_transmittance(want[:, j, i], d, bias, overestimation) for i, j in texels for d in depths]
    assert np.abs(t - expect).max() < 5e-3
    outside = sample_points(frame, vol.to_world(np.array([[0.5 + 0.5 / 32, 0.5 + 0.5 / 32, 1.2], [0.5, 0.5, -0.1]])))
    assert outside[0] == pytest.approx(np.exp(-want[0, 16, 16]), rel=1e-4) and outside[1] == 1.0


def test_the_bound_brackets_the_truth_and_two_layers_are_exact(runner):
    """Over a ray, the lower bound (overestimation 0) lets through at least the exact light and
    the upper bound (1) at most; with all the optical depth at two depths (two particles on one
    ray) four moments determine it, so between them the bounds agree with the exact T."""
    p = make_particles([[0, 1.0, 0], [0, 3.0, 0]], radius=2.0, alpha=0.5)
    light = (0, -1, 0)
    t = {}
    for o in (0.0, 1.0):
        frame, _ = run(runner, p, light=light, moments__overestimation=o)
        pts = frame["psm.volume"].to_world(np.array([[0.5 + 0.5 / 32] * 2 + [z] for z in (0.2, 0.5, 0.8)]))
        t[o] = sample_points(frame, pts)
    exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
    assert (t[0.0] >= exact - 2e-3).all() and (t[1.0] <= exact + 2e-3).all(), (t, exact)
    assert np.abs(t[0.0] - exact).max() < 0.01 and np.abs(t[1.0] - exact).max() < 0.01


def test_against_the_exact_reference_on_a_small_cloud(runner):
    """Stated tolerance, from this test's own measurement (RMSE over 600 cloud points): within
    0.09 in float32 and float16 (bias 5e-5) alike, and within 0.01 of each other."""
    p = cloud(800, seed=2, alpha=0.3, radius=0.4)
    rng = np.random.default_rng(0)
    pts = p.position[rng.integers(0, 800, 600)].astype(np.float64) + rng.normal(size=(600, 3)) * 0.3
    ref = reference_transmittance(p.position, p.radius, p.alpha, LIGHT, pts)
    rmse = {}
    for precision, bias in (("float32", 5e-7), ("float16", 5e-5)):
        frame, ch = run(runner, p, moments__resolution=64, moments__precision=precision, moments__bias=bias)
        t = sample_points(frame, pts)
        assert_sound(ch, t)
        rmse[precision] = np.sqrt(np.mean((t - ref) ** 2))
    assert max(rmse.values()) < 0.09 and abs(rmse["float32"] - rmse["float16"]) < 0.01, rmse


@pytest.mark.parametrize("precision", ["float32", "float16"])
@pytest.mark.parametrize("alpha", [0.0, 1e-6, 1.0])
def test_sound_for_every_alpha(runner, alpha, precision):
    p = cloud(300, seed=5, alpha=alpha, radius=0.5)
    frame, ch = run(runner, p, moments__precision=precision, moments__bias=5e-5 if precision == "float16" else 5e-7)
    vol = frame["psm.volume"]
    pts, _ = ray_points(vol, (0.5, 0.5))
    t = sample_points(frame, np.concatenate([pts, p.position.astype(np.float64)]))
    assert_sound(ch, t)
    tau, _ = texel_taus(p, vol, 32)
    if alpha == 0.0:
        assert not ch.any() and (t == 1.0).all()
    elif alpha == 1e-6:
        assert 0 < ch[0].max() < 1e-3 and 1 - 1e-3 < t.min() < 1.0
    else:
        # Each blend rounds the sum to the storage: a few ulps of float32, ~1% over the ray in half.
        tol = 2e-3 if precision == "float32" else 1e-2
        assert np.abs(ch[0] - tau.sum(-1)).max() < tol * tau.sum(-1).max() and t.min() < 1e-3


def test_one_particle_casts_its_own_factor_beyond_it(runner):
    p = make_particles([[0.3, 2.0, -0.2]], radius=0.6, alpha=0.4)
    frame, ch = run(runner, p, light=(0, -1, 0))
    vol = frame["psm.volume"]
    t = sample_points(frame, vol.to_world(np.array([[0.5, 0.5, 1.5], [0.5, 0.5, 1.0], [0.5, 0.5, -0.5]])))
    assert t[0] == pytest.approx(0.6, abs=0.01) and t[1] == pytest.approx(t[0], abs=1e-6) and t[2] == 1.0
    assert_sound(ch, t)


def test_grazing_light_and_many_particles(runner):
    """200K particles (what runs in seconds on llvmpipe; 1M is left to the bench) under a light
    that grazes the cloud, both precisions: finite, in [0, 1], darker beyond than in front."""
    p = cloud(200_000, seed=6, alpha=0.05, radius=0.05)
    for light in (LIGHT, (1.0, -1e-3, 0.0)):
        for precision, bias in (("float32", 5e-7), ("float16", 5e-5)):
            frame, ch = run(runner, p, light=light, moments__resolution=64, moments__precision=precision,
                            moments__bias=bias)
            pts, _ = ray_points(frame["psm.volume"], (0.5, 0.5), 32)
            t = sample_points(frame, pts)
            assert_sound(ch, t)
            assert t[-1] < 0.5 < t[0], (light, precision)


def test_reversed_particle_order_gives_the_same_map(runner):
    p = cloud(3000, seed=7, alpha=0.3)
    _, a = run(runner, p)
    rev = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    _, b = run(runner, rev)
    assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max()  # float blending: a few ulps


def test_float16_halves_the_memory(runner, monkeypatch):
    """The map's textures, as the GL driver sizes them, halve (the binned path's bins, sized by the
    particles, come on top); and what the technique reports is what its builds made and hold,
    counted from the GL objects (tests/depth_map_model.py's BuildMemory), at both precisions."""
    p = cloud(100)
    held = BuildMemory(runner.ctx, MomentsTechnique, monkeypatch)
    map_bytes = {}
    for precision, bias in (("float32", 5e-7), ("float16", 5e-5)):
        run(runner, p, moments__resolution=64, moments__precision=precision, moments__bias=bias)
        tech = runner.pass_.technique
        assert (tech.memory_bytes(),) * 2 == held.bytes(), precision
        map_bytes[precision] = sum(held.driver._texture_bytes(tex.glo) for tex in tech.map.textures)
    assert held.builds == 2
    assert map_bytes["float32"] == 64 * 64 * (4 + 1) * 4 and map_bytes["float16"] == map_bytes["float32"] // 2


def test_light_leaks_on_the_layers_scene(runner):
    """The known failure, measured on assets/scenes/layers.toml (64² maps, 3 light rays of 96
    points): behind the first of four far-apart layers the bound cannot tell where the optical
    depth sits and lets through too much light: max(T - T_ref) 0.44 at MBOIT's overestimation
    0.25 and 0.94 with the lower bound, against 0.24 for a 64³ optical-depth PSM (0.04 before
    issue 36, when its sampling lerped tau between slices: darker inside a slice, which hid the
    layer's step but darkened a thick cloud's lit front; now it lerps T, as rgba8 does)."""
    leak = {name: layers_leak(runner, **{"psm__mode": "moments", **kw})
            for name, kw in (("moments", {}), ("lower", {"moments__overestimation": 0.0}),
                             ("psm", {"psm__mode": "psm", "psm__format": "optical_depth"}))}
    assert leak["moments"] > 0.3 and leak["lower"] > 0.7 and leak["psm"] < 0.3 and leak["psm"] < leak["moments"] - 0.1, leak
