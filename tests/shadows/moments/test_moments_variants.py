"""The moments variants of issue 15 (app/shadows/moments/): 8 power moments and 2 or 4
trigonometric ones, against their float64 reference (app/shadows/moments/reconstruction.py) and
the exact reference; 8 moments leak less than 4 on the layers scene, measured; the quantization
transform, measured against float32 and float64 (in float16 additive storage it does not help:
see its test)."""
import numpy as np
import pytest

from app.reference.transmittance import reference_transmittance
from app.shadows.moments import reconstruction as rec
from app.shadows.sampling import sample_points

from app.shadows.moments.technique import CONSTANTS
from depth_map_model import (TRIG_PHASE_SCALE, assert_sound, layers_leak, layers_transmittance, model_channels,
                             moments_fraction, moments_transmittance, power_channels, ray_points, texel_points,
                             texel_taus, run_map, runner)  # noqa: F401 (runner: a fixture)
from shadow_frames import LIGHT, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)

VARIANTS = [("power", 4), ("power", 8), ("trigonometric", 4), ("trigonometric", 8)]
# float32 biases, measured (psmlab accuracy --suite techniques and a sweep of 5e-7..5e-4 on the
# small cloud, and the 4-layer test below, where the Hankel matrix is singular but for the bias):
# every variant but 4 power moments wants 5e-5 in float32 where a ray holds few layers.
BIAS = {("power", 4): 5e-7, ("power", 8): 5e-5, ("trigonometric", 4): 5e-5, ("trigonometric", 8): 5e-5}


def run(runner, particles, basis, count, light=LIGHT, **kw):
    kw = {"moments__basis": basis, "moments__count": count, "moments__bias": BIAS[basis, count], **kw}
    return run_map(runner, "moments", particles, light, **kw)


@pytest.mark.parametrize("basis,count", VARIANTS)
def test_glsl_matches_the_float64_reconstruction(runner, basis, count):
    p = cloud(40, seed=4, alpha=0.35, radius=0.9, spread=(1.2, 0.8, 1.2))
    frame, ch = run(runner, p, basis, count)
    vol = frame["psm.volume"]
    tau, depth = texel_taus(p, vol, 32)
    want = model_channels(tau, depth, basis, count)  # the papers' sums (tests/depth_map_model.py)
    assert ch.shape == (count + 1, 32, 32)
    assert np.abs(ch - want).max() < 1e-4 * max(1.0, np.abs(want).max())
    texels = [(16, 16), (10, 20), (20, 9), (14, 12)]
    depths = [0.05, 0.3, 0.5, 0.77, 0.99]
    t = sample_points(frame, texel_points(vol, 32, texels, depths))
    expect = [rec.transmittance(want[:, j, i], d, basis, count, BIAS[basis, count], 0.25) for i, j in texels for d in depths]
    print(basis, count, np.abs(t - expect).max())
    assert np.abs(t - expect).max() < 5e-3


@pytest.mark.parametrize("basis,count", VARIANTS)
def test_the_reference_channels_are_the_papers_moments(basis, count):
    """reconstruction.py's channels (map_channels, moment_terms) against tests/depth_map_model.py's
    sums from the formulas: power moments of 2 depth - 1, or cos / sin of k times the phase of the
    wrapping zone (Muenstermann et al. 2018: 0.1 pi), which is also the scale the GLSL is given."""
    assert CONSTANTS["MOMENTS_PHASE_SCALE"] == pytest.approx(TRIG_PHASE_SCALE, rel=1e-15)
    rng = np.random.default_rng(11)
    tau, depth = rng.uniform(0.0, 2.0, (3, 5, 9)), rng.uniform(0.0, 1.0, 9)  # 3 x 5 texels, 9 particles
    want = model_channels(tau, depth, basis, count)
    assert want.shape == (count + 1, 3, 5)
    assert np.abs(rec.map_channels(tau, depth, basis, count) - want).max() < 1e-12
    one = model_channels(np.eye(9), depth, basis, count).T  # (9, count + 1): unit optical depth at each depth
    assert np.abs(rec.moment_terms(depth, basis, count) - one).max() < 1e-12


@pytest.mark.parametrize("basis,count", VARIANTS)
def test_the_reference_bounds_are_exact_for_up_to_count_over_2_layers(basis, count):
    """With at most count / 2 depths on a ray the moments determine the distribution (the moment
    matrix is singular: tests/depth_map_model.py's layers_transmittance), so as the bias goes to 0
    both bounds give the exact T between the layers; at a layer's own depth the bound counts
    ``overestimation`` of that layer: T = exp(-(tau before + o tau_k)). Measured on random layers
    at bias 1e-10: errors under 3e-7 between the layers, under 2e-9 at them."""
    rng = np.random.default_rng(5)
    checked = 0
    for layers in range(1, count // 2 + 1):
        for _ in range(6):
            depth = np.sort(rng.uniform(0.03, 0.97, layers))
            if layers > 1 and np.diff(depth).min() < 0.1:
                continue
            tau = rng.uniform(0.1, 2.0, layers)
            ch = model_channels(tau, depth, basis, count)
            for o in (0.0, 0.25, 1.0):
                for d in np.concatenate([[0.01, 0.99], (depth[1:] + depth[:-1]) / 2]):
                    got = rec.transmittance(ch, d, basis, count, 1e-10, o)
                    assert got == pytest.approx(layers_transmittance(tau, depth, d), abs=1e-5), (depth, tau, d, o)
                for k, d in enumerate(depth):
                    got = rec.transmittance(ch, d, basis, count, 1e-10, o)
                    assert got == pytest.approx(np.exp(-(tau[:k].sum() + o * tau[k])), abs=1e-7), (depth, tau, k, o)
            checked += 1
    assert checked >= 2 * (count // 2)


def test_4_trigonometric_moments_resolve_two_layers_exactly(runner):
    """Two particles on a ray, 2 complex trigonometric moments: on the GPU both bounds give the
    exact T (the closed form above) between and beyond the layers, up to float32 rounding of the sums."""
    p = make_particles([[0, 1.0, 0], [0, 3.0, 0]], radius=2.0, alpha=0.5)
    light = (0, -1, 0)
    for o in (0.0, 1.0):
        frame, _ = run(runner, p, "trigonometric", 4, light=light, moments__overestimation=o)
        vol = frame["psm.volume"]
        pts = vol.to_world(np.array([[0.5 + 0.5 / 32] * 2 + [z] for z in (0.2, 0.5, 0.8)]))
        exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
        t = sample_points(frame, pts)
        assert np.abs(t - exact).max() < 0.01, (o, t, exact)


def test_the_4_power_reference_agrees_with_the_closed_form_model():
    """Two float64 implementations of the 4-moment bound: reconstruction.py's (numpy.roots,
    Vandermonde weights) and tests/depth_map_model.py's (MBOIT's quadratic)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        tau, d = rng.uniform(0.05, 1.0, 7), rng.uniform(0.02, 0.98, 7)
        ch = rec.map_channels(tau, d, "power", 4)
        for z in (0.1, 0.45, 0.8):
            for o in (0.0, 0.25, 1.0):
                assert rec.fraction_before(ch, z, "power", 4, 5e-7, o) == pytest.approx(
                    moments_fraction(ch[1:] / ch[0], 2 * z - 1, 5e-7, o), abs=1e-9)


@pytest.mark.parametrize("basis", ["power", "trigonometric"])
def test_8_moments_resolve_four_layers_exactly(runner, basis):
    """All the optical depth at 4 depths on a ray: 8 moments (5 support points) determine it, so
    both bounds give the exact T between the layers, on the GPU as in float64, up to what float32
    rounding of the sums does to the near-singular 5x5 Hankel matrix: the odd moments are 0 here
    and hold ~1e-7 of rounding, which moves T by up to 0.009 (raster splat) or 0.018 (binned
    sums, whose channels differ from the splat's by that rounding alone)."""
    p = make_particles([[0, y, 0] for y in (1.0, 2.0, 3.0, 4.0)], radius=3.0, alpha=0.4)
    light = (0, -1, 0)
    frame, _ = run(runner, p, basis, 8, light=light, moments__overestimation=0.0)
    vol = frame["psm.volume"]
    layer_depths = np.sort(vol.to_volume(p.position.astype(np.float64))[:, 2])
    between = (layer_depths[:-1] + layer_depths[1:]) / 2
    pts = vol.to_world(np.array([[0.5 + 0.5 / 32] * 2 + [z] for z in between]))
    exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
    for o in (0.0, 1.0):
        frame, _ = run(runner, p, basis, 8, light=light, moments__overestimation=o)
        t = sample_points(frame, pts)
        assert np.abs(t - exact).max() < 0.02, (o, t, exact)


@pytest.mark.parametrize("basis,count", VARIANTS)
def test_against_the_exact_reference_on_a_small_cloud(runner, basis, count):
    """Stated tolerance, from this test's own measurement (RMSE over 600 cloud points, 64² map):
    every variant within 0.09 of the exact T."""
    p = cloud(800, seed=2, alpha=0.3, radius=0.4)
    rng = np.random.default_rng(0)
    pts = p.position[rng.integers(0, 800, 600)].astype(np.float64) + rng.normal(size=(600, 3)) * 0.3
    ref = reference_transmittance(p.position, p.radius, p.alpha, LIGHT, pts)
    frame, ch = run(runner, p, basis, count, moments__resolution=64)
    t = sample_points(frame, pts)
    assert_sound(ch, t)
    rmse = float(np.sqrt(np.mean((t - ref) ** 2)))
    print(basis, count, rmse)
    assert rmse < 0.09


@pytest.mark.parametrize("basis,count", VARIANTS[1:])
@pytest.mark.parametrize("alpha", [0.0, 1e-6, 1.0])
def test_sound_for_every_alpha(runner, basis, count, alpha):
    p = cloud(300, seed=5, alpha=alpha, radius=0.5)
    frame, ch = run(runner, p, basis, count)
    pts, _ = ray_points(frame["psm.volume"], (0.5, 0.5))
    t = sample_points(frame, np.concatenate([pts, p.position.astype(np.float64)]))
    assert_sound(ch, t)
    if alpha == 0.0:
        assert not ch.any() and (t == 1.0).all()
    elif alpha == 1e-6:
        assert 1 - 1e-3 < t.min() <= 1.0
    else:
        assert t.min() < 1e-3


@pytest.mark.parametrize("basis,count", VARIANTS[1:])
def test_reversed_particle_order_gives_the_same_map(runner, basis, count):
    p = cloud(3000, seed=7, alpha=0.3)
    _, a = run(runner, p, basis, count)
    rev = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    _, b = run(runner, rev, basis, count)
    assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max()


@pytest.mark.parametrize("basis", ["power", "trigonometric"])
def test_8_moments_leak_less_than_4_on_the_layers_scene(runner, basis):
    leak = {n: layers_leak(runner, psm__mode="moments", moments__basis=basis, moments__count=n,
                           moments__bias=BIAS[basis, n]) for n in (4, 8)}
    print(basis, leak)
    assert leak[8] < 0.75 * leak[4], leak


def test_quantize_changes_only_4_power_moments(runner):
    p = cloud(200, seed=3)
    _, plain = run(runner, p, "trigonometric", 4)
    _, asked = run(runner, p, "trigonometric", 4, moments__quantize=True)
    _, power = run(runner, p, "power", 4)
    _, quantized = run(runner, p, "power", 4, moments__quantize=True)
    assert np.array_equal(plain, asked) and np.abs(power[1:] - quantized[1:]).max() > 0.1


@pytest.mark.parametrize("basis,count", VARIANTS)
@pytest.mark.parametrize("precision", ["float32", "float16"])
def test_finite_at_the_smallest_bias(runner, basis, count, precision):
    """moments.bias at its schema minimum (1e-8), where the moment matrix may not stay positive
    definite: T stays finite and in [0, 1]."""
    p = cloud(3000, seed=9, alpha=0.6, radius=0.4)
    frame, ch = run(runner, p, basis, count, moments__precision=precision, moments__bias=1e-8)
    vol = frame["psm.volume"]
    pts = texel_points(vol, 32, [(i, j) for i in range(4, 29, 3) for j in range(4, 29, 3)], np.linspace(0.02, 0.98, 7))
    assert_sound(ch, sample_points(frame, pts))


def test_the_quantization_matrices_invert_and_map_the_moment_curve_into_the_unit_cube():
    q, qi = rec.quantization_matrices()
    assert np.abs(q @ qi - np.eye(5)).max() < 1e-9
    stored = power_channels(np.eye(101), np.linspace(0, 1, 101), 4).T @ q.T  # unit optical depth at each depth
    assert stored[:, 0] == pytest.approx(1.0) and stored[:, 1:].min() > -0.05 and stored[:, 1:].max() < 1.05


def test_the_quantization_transform_measured_in_float32_and_float16(runner):
    """Measured: over a cloud's texels and depths, RMS |T - T_float64| (T_float64: the float64
    reconstruction of the exactly summed moments: tests/depth_map_model.py's sums and MBOIT closed
    form, which test_the_4_power_reference_agrees_with_the_closed_form_model holds to reconstruction.py's), same bias. In float32 the transform is exact
    (the inverse recovers the moments). In float16 additive storage it is WORSE than plain
    moments on llvmpipe (0.0099 against 0.0014): Peters & Klein designed it for fixed-point
    storage of normalized moments (uniform rounding), while a float16 blend rounds each sum
    relative to its size and the inverse (entries up to ~80) amplifies that. Issue 15 expected
    the opposite; this test keeps the measured answer."""
    p = cloud(2000, seed=8, alpha=0.25, radius=0.35)
    err = {}
    for name, precision, quantize in (("f32", "float32", False), ("f32q", "float32", True),
                                      ("f16", "float16", False), ("f16q", "float16", True)):
        frame, _ = run(runner, p, "power", 4, moments__precision=precision, moments__quantize=quantize,
                       moments__bias=5e-5, moments__resolution=32)
        vol = frame["psm.volume"]
        tau, depth = texel_taus(p, vol, 32)
        want = power_channels(tau, depth, 4)
        texels = [(i, j) for i in range(8, 25, 4) for j in range(8, 25, 4) if want[0, j, i] > 0.5]
        depths = np.linspace(0.05, 0.95, 10)
        t = sample_points(frame, texel_points(vol, 32, texels, depths))
        ref = [moments_transmittance(want[:, j, i], d, 5e-5, 0.25) for i, j in texels for d in depths]
        err[name] = float(np.sqrt(np.mean((t - np.array(ref)) ** 2)))
    assert err["f32"] < 1e-5 and err["f32q"] < 1e-5, err
    assert err["f16"] < 5e-3 and err["f16q"] > 2 * err["f16"], err
