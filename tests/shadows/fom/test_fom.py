"""Fourier opacity mapping (psm.mode=fom, app/shadows/fom/) on llvmpipe: the map and its
reconstruction against float64 models of the paper's formulas (tests/depth_map_model.py) and the
exact reference, the extremes, order independence, and the ringing it is known for, measured."""
import numpy as np
import pytest

from app.reference.transmittance import reference_transmittance
from app.scene import load_scene, particles_at, light_direction, scene_settings
from app.shadows.fom.technique import DEPTH_MARGIN, window_factors
from app.shadows.sampling import sample_points
from app import SCENE_DIR

from depth_map_model import (assert_sound, fom_channels, fom_tau, ray_points, texel_points, texel_taus, run_map, runner)  # noqa: F401 (runner: a fixture)
from shadow_frames import LIGHT, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)


def run(runner, particles, light=LIGHT, **kw):
    return run_map(runner, "fom", particles, light, **kw)


def test_window_factors_closed_forms():
    assert window_factors("none", 3) == [1.0, 1.0, 1.0]
    assert window_factors("hanning", 1) == pytest.approx([0.5])  # 0.5 (1 + cos(pi / 2))
    assert window_factors("lanczos", 1) == pytest.approx([2 / np.pi])  # sinc(1/2)
    with pytest.raises(ValueError, match="fom.window"):
        window_factors("box", 2)


@pytest.mark.parametrize("terms,window", [(1, "none"), (3, "hanning"), (8, "lanczos")])
def test_map_and_reconstruction_match_the_float64_model(runner, terms, window):
    p = cloud(40, seed=4, alpha=0.35, radius=0.9, spread=(1.2, 0.8, 1.2))
    frame, ch = run(runner, p, fom__coefficients=terms, fom__window=window)
    vol = frame["psm.volume"]
    tau, depth = texel_taus(p, vol, 32)
    want = fom_channels(tau, depth, terms, DEPTH_MARGIN)
    assert ch.shape == (2 * terms + 1, 32, 32)
    assert np.abs(ch - want).max() < 1e-4 * max(1.0, np.abs(want).max())
    texels = [(16, 16), (10, 20), (20, 9), (0, 0)]
    depths = [0.05, 0.3, 0.5, 0.77, 0.99]
    t = sample_points(frame, texel_points(vol, 32, texels, depths))
    sigma = window_factors(window, terms)
    expect = [np.exp(-fom_tau(want[:, j, i], d, terms, DEPTH_MARGIN, sigma)) for i, j in texels for d in depths]
    assert np.abs(t - expect).max() < 2e-3
    # Beyond the volume: exactly the whole ray's optical depth; in front of it, nothing.
    outside = sample_points(frame, vol.to_world(np.array([[0.5 + 0.5 / 32, 0.5 + 0.5 / 32, 1.2], [0.5, 0.5, -0.1]])))
    assert outside[0] == pytest.approx(np.exp(-want[0, 16, 16]), rel=1e-4) and outside[1] == 1.0


def test_against_the_exact_reference_on_a_small_cloud(runner):
    """Stated tolerance, from this test's own measurement (RMSE over 600 cloud points): K = 8
    within 0.05, K = 1 within 0.12 and worse than K = 8 (more terms, closer)."""
    p = cloud(800, seed=2, alpha=0.3, radius=0.4)
    rng = np.random.default_rng(0)
    pts = p.position[rng.integers(0, 800, 600)].astype(np.float64) + rng.normal(size=(600, 3)) * 0.3
    ref = reference_transmittance(p.position, p.radius, p.alpha, LIGHT, pts)
    rmse = {}
    for k in (1, 8):
        frame, ch = run(runner, p, fom__resolution=64, fom__coefficients=k, fom__window="none")
        t = sample_points(frame, pts)
        assert_sound(ch, t)
        rmse[k] = np.sqrt(np.mean((t - ref) ** 2))
    assert rmse[8] < 0.05 and rmse[1] < 0.12 and rmse[8] < rmse[1], rmse


@pytest.mark.parametrize("alpha", [0.0, 1e-6, 1.0])
def test_sound_for_every_alpha(runner, alpha):
    p = cloud(300, seed=5, alpha=alpha, radius=0.5)
    frame, ch = run(runner, p, fom__coefficients=8, fom__window="none")
    vol = frame["psm.volume"]
    pts, _ = ray_points(vol, (0.5, 0.5))
    t = sample_points(frame, np.concatenate([pts, p.position.astype(np.float64)]))
    assert_sound(ch, t)
    if alpha == 0.0:
        assert not ch.any() and (t == 1.0).all()
    elif alpha == 1e-6:
        assert 0 < ch[0].max() < 1e-3 and t.min() < 1.0 and t.min() > 1 - 1e-3
    else:
        # Opaque particles: -ln(1 - falloff) at each texel (capped at 16), summed; T near 0.
        tau, _ = texel_taus(p, vol, 32)
        assert np.abs(ch[0] - tau.sum(-1)).max() < 1e-4 * tau.sum(-1).max() and t.min() < 1e-3


def test_one_particle_casts_its_own_factor_beyond_it(runner):
    p = make_particles([[0.3, 2.0, -0.2]], radius=0.6, alpha=0.4)
    frame, ch = run(runner, p, light=(0, -1, 0), fom__coefficients=4)
    vol = frame["psm.volume"]
    t = sample_points(frame, vol.to_world(np.array([[0.5, 0.5, 1.5], [0.5, 0.5, 1.0], [0.5, 0.5, -0.5]])))
    ref = reference_transmittance(p.position, p.radius, p.alpha, (0, -1, 0), vol.to_world(np.array([[0.5, 0.5, 1.5]])))
    assert t[0] == pytest.approx(ref[0], abs=0.01) and t[0] == pytest.approx(0.6, abs=0.01)
    assert t[1] == pytest.approx(t[0], abs=1e-6) and t[2] == 1.0
    assert_sound(ch, t)


def test_grazing_light_and_many_particles(runner):
    """200K particles (what runs in seconds on llvmpipe; 1M is left to the bench) under a light
    that grazes the cloud: finite, in [0, 1], darker beyond than in front."""
    p = cloud(200_000, seed=6, alpha=0.05, radius=0.05)
    for light in (LIGHT, (1.0, -1e-3, 0.0)):
        frame, ch = run(runner, p, light=light, fom__resolution=64, fom__coefficients=8, fom__window="none")
        pts, _ = ray_points(frame["psm.volume"], (0.5, 0.5), 32)
        t = sample_points(frame, pts)
        assert_sound(ch, t)
        assert t[-1] < 0.5 < t[0], light


def test_reversed_particle_order_gives_the_same_map(runner):
    p = cloud(3000, seed=7, alpha=0.3)
    _, a = run(runner, p, fom__coefficients=8)
    rev = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    _, b = run(runner, rev, fom__coefficients=8)
    # Float blending: the same sums in another order, a few ulps of the largest value apart.
    assert np.abs(a - b).max() <= 1e-5 * np.abs(a).max()


def max_rise_along_rays(frame, p, light, uvs=((0.5, 0.5), (0.4, 0.6), (0.6, 0.45)), n=96):
    """Largest increase of T from one point to the next along light rays (the exact T never
    rises: checked), i.e. light that the reconstruction lets come back behind a sheet."""
    worst = 0.0
    for uv in uvs:
        pts, _ = ray_points(frame["psm.volume"], uv, n)
        exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
        assert (np.diff(exact) <= 1e-12).all()
        worst = max(worst, float(np.diff(sample_points(frame, pts)).max()))
    return worst


def test_ringing_on_the_sheets_scene(runner):
    """The known failure, measured on assets/scenes/sheets.toml (64² map, 3 rays of 96 points):
    the unwindowed series has negative density lobes, so T rises along the ray behind a sheet
    (measured: 0.014 at K = 2, 0.032 at K = 8); the Hanning window removes it (0.001 at K = 8)
    and the PSM never does it."""
    scene = load_scene(SCENE_DIR / "sheets.toml")
    s = scene_settings(scene)
    p = particles_at(scene, s)
    light = light_direction(scene, s)
    rise = {}
    for k, window in ((2, "none"), (8, "none"), (8, "hanning")):
        frame, _ = run(runner, p, light=light, fom__resolution=64, fom__coefficients=k, fom__window=window)
        rise[k, window] = max_rise_along_rays(frame, p, light)
    frame = runner.run(p, light_dir=light, psm__mode="psm", psm__format="optical_depth")
    rise["psm"] = max_rise_along_rays(frame, p, light)
    assert rise[2, "none"] > 0.01 and rise[8, "none"] > 0.02, rise
    assert rise[8, "hanning"] < 0.005 and rise["psm"] < 1e-6, rise
