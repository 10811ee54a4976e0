"""The PSM at the extremes (issue 36), against float64 references computed without the shaders:
sub-texel particles keep their integral (the compute voxelizations' deposit,
shaders/shadows/psm/footprint.glsl) and a cloud of them its mean transmittance; the
optical-depth format is as good as rgba8 at a thick cloud's lit front (shaders/shadows/psm/sample.glsl)."""
import numpy as np
import pytest

from app.reference.transmittance import reference_transmittance
from app.shadows.sampling import sample_points
from shadow_frames import PsmRunner, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)

DOWN = (0.0, -1.0, 0.0)
SUB = 8  # sample points per texel side: bilinear T is integrated exactly by this midpoint rule


@pytest.fixture
def psm(ctx, shaders):
    runner = PsmRunner(ctx, shaders)
    yield runner
    runner.release()


def isolated_particles(n_texels_apart=12):
    """Particles of radius 0.004..0.06 world units (0.03 to 0.5 texels at 64², up to 2 at 256²)
    on a lattice with a random sub-texel jitter, far enough apart that their shadows never overlap,
    and four corner particles that fix the volume's extent (8.4 world units across)."""
    rng = np.random.default_rng(36)
    xs = np.linspace(-3.0, 3.0, 5)
    pos = np.array([[x, 3.0 + 0.2 * rng.random(), z] for x in xs for z in xs]) + np.r_[0.05, 0, 0.05] * rng.random((25, 3))
    radius = np.geomspace(0.004, 0.06, len(pos)).astype(np.float32)
    corners = np.array([[sx * 4.0, 3.0, sz * 4.0] for sx in (-1, 1) for sz in (-1, 1)])
    p = make_particles(np.concatenate([pos, corners]), radius=0.2, alpha=0.5)
    p.radius[:len(pos)] = radius
    return p, len(pos)


def shadow_integrals(frame, particles, count, res):
    """The integral of 1 - T over the far side of the volume around each of the first ``count``
    particles (world units^2): a window of +-4 texels, SUB^2 points a texel."""
    vol = frame["psm.volume"]
    uvw = vol.to_volume(particles.position[:count].astype(np.float64))
    k = (np.arange(8 * SUB) + 0.5) / SUB - 4.0  # offsets in texels
    area = vol.extent[0] * vol.extent[1] / (res * SUB) ** 2
    out = []
    for u, v, _ in uvw:
        i, j = np.floor(u * res), np.floor(v * res)  # the window is aligned to the texel grid
        gu, gv = np.meshgrid((i + k) / res, (j + k) / res)
        pts = vol.to_world(np.stack([gu.ravel(), gv.ravel(), np.ones(gu.size)], axis=1))
        out.append(float((1.0 - sample_points(frame, pts)).sum() * area))
    return np.array(out)


@pytest.mark.parametrize("res", [64, 256])
@pytest.mark.parametrize("voxelize", ["compute", "binned"])
def test_sub_texel_particles_keep_their_integral(psm, voxelize, res):
    """Each particle's shadow, integrated over the plane behind it, is its closed-form integral
    alpha pi r^2 / 3, however small it is against a texel; the talk's raster path loses most."""
    p, n = isolated_particles()
    exact = p.alpha[:n].astype(np.float64) * np.pi * p.radius[:n].astype(np.float64) ** 2 / 3.0
    frame = psm.run(p, light_dir=DOWN, psm__resolution=res, psm__depth=64, psm__format="optical_depth",
                    psm__voxelize=voxelize)
    assert psm.ctx.error == "GL_NO_ERROR"
    got = shadow_integrals(frame, p, n, res)
    # float16 tau (3 decimal digits) and 2^-16 fixed point: a few parts in a thousand
    np.testing.assert_allclose(got, exact, rtol=0.01)
    raster = shadow_integrals(psm.run(p, light_dir=DOWN, psm__resolution=res, psm__depth=64,
                                      psm__format="optical_depth", psm__voxelize="raster"), p, n, res)
    lost = np.abs(raster - exact) > 0.1 * exact
    assert lost.sum() >= 5, (raster / exact)  # the talk's path: texel centres inside the disc only


@pytest.mark.parametrize("fmt", ["rgba8", "optical_depth"])
def test_a_sub_texel_cloud_keeps_its_mean_transmittance(psm, fmt):
    """30,000 particles of radius 0.025 (about a fifth of a 64² texel): the mean T over a lattice
    of points behind the cloud and over random points inside its volume (both independent of
    the particles) equals the exact mean."""
    p = cloud(30000, seed=7, alpha=0.9, radius=0.025, spread=(1.0, 0.5, 1.0))
    frame = psm.run(p, light_dir=DOWN, psm__resolution=64, psm__depth=64, psm__format=fmt, psm__voxelize="compute")
    vol = frame["psm.volume"]
    g = (np.arange(64) + 0.5) / 64
    gu, gv = np.meshgrid(0.15 + 0.7 * g, 0.15 + 0.7 * g)
    behind = vol.to_world(np.stack([gu.ravel(), gv.ravel(), np.ones(gu.size)], axis=1))
    inside = vol.to_world(np.random.default_rng(3).random((4000, 3)) * [0.7, 0.7, 1.0] + [0.15, 0.15, 0.0])
    for pts in (behind, inside):
        ref = reference_transmittance(p.position, p.radius, p.alpha, DOWN, pts)
        t = sample_points(frame, pts)
        assert 0.3 < ref.mean() < 0.9  # a cloud that shadows, not an opaque or an empty one
        assert t.mean() == pytest.approx(ref.mean(), abs=0.01)


def test_optical_depth_is_as_good_as_rgba8_at_a_thick_clouds_lit_front(psm):
    """10,000 particles of radius 0.5 and alpha 0.99: where the exact T is above 0.5 (the lit
    front) the optical-depth format's error is no worse than rgba8's, and not biased dark;
    where it is below 0.01 both are within 0.01."""
    p = cloud(10000, seed=11, alpha=0.99, radius=0.5, spread=(2, 1, 2))
    rng = np.random.default_rng(5)
    idx = rng.integers(0, p.count, 4000)
    v = rng.normal(size=(4000, 3))
    v *= (rng.random((4000, 1)) ** (1 / 3)) * 2 * 0.5 / np.linalg.norm(v, axis=1, keepdims=True)
    pts = p.position[idx].astype(np.float64) + v  # the documented cloud points: within 2 r of a centre
    ref = reference_transmittance(p.position, p.radius, p.alpha, DOWN, pts)
    lit, dark = ref > 0.5, ref < 0.01
    assert lit.sum() > 100 and dark.sum() > 1000
    err = {}
    for fmt in ("rgba8", "optical_depth"):
        e = sample_points(psm.run(p, light_dir=DOWN, psm__format=fmt, psm__voxelize="compute"), pts) - ref
        err[fmt] = (np.sqrt(np.mean(e[lit] ** 2)), e[lit].mean(), np.sqrt(np.mean(e[dark] ** 2)))
    rms8, mean8, _ = err["rgba8"]
    rms, mean, dark_rms = err["optical_depth"]
    assert rms <= rms8 * 1.02 + 1e-4, err
    assert mean >= mean8 - 0.002, err  # before issue 36 it lerped tau: biased dark by twice rgba8's mean
    assert dark_rms < 0.01, err


def test_the_lost_fraction_is_what_8_bit_rounding_drops():
    """lost_fraction (a closed form) against a float64 integration of the rounding itself: the
    opacity of a particle's disc where 1 - alpha (1 - q)^2, stored in 8 bits, reads back 1."""
    from app.shadows.psm.loss import lost_fraction

    q = (np.arange(200_000) + 0.5) / 200_000  # area within the disc is uniform in q
    for alpha in (1e-3, 1.5e-3, 2e-3, 5e-3, 0.02, 0.1, 0.5):
        opacity = alpha * (1.0 - q) ** 2
        lost = np.round((1.0 - opacity) * 255.0) == 255.0
        assert lost_fraction(alpha) == pytest.approx(opacity[lost].sum() / opacity.sum(), abs=2e-3), alpha


@pytest.mark.parametrize("voxelize, fmt, alpha, said", [
    ("raster", "rgba8", 0.001, "every particle rounds to nothing"),
    ("raster", "rgba8", 0.02, "3% of its opacity"),
    ("raster", "rgba8", None, None),  # the default scene's particles: under 1% lost, not worth saying
    ("raster", "optical_depth", 0.001, None),
    ("compute", "rgba8", 0.001, None),
])
def test_the_frame_names_the_talks_8_bit_loss_and_what_avoids_it(gl_session, default_scene, voxelize, fmt, alpha, said):
    from app.capture import render_headless
    from conftest import small_settings

    s = small_settings(default_scene, **{"psm.voxelize": voxelize, "psm.format": fmt, "particles.alpha": alpha})
    renderer, _ = render_headless(gl_session, default_scene, s)
    try:
        loss = renderer.last_frame.stats.get("psm.precision_loss")
    finally:
        renderer.release()
    if said is None:
        assert loss is None
    else:
        assert said in loss and "psm.voxelize=compute" in loss and "psm.format=optical_depth" in loss
