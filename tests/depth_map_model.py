"""Float64 numpy models of the depth-function maps (psm.mode=fom and moments) for
tests/shadows/fom/ and tests/shadows/moments/, written from the papers' formulas, not from the
GLSL: each texel's channels summed over the particles, and the reconstruction at a depth; and
the runner both test modules drive the pass with."""
from __future__ import annotations

import numpy as np
import pytest

from app import SCENE_DIR
from app.reference.transmittance import reference_transmittance
from app.scene import light_direction, load_scene, particles_at, scene_settings
from app.shadows.sampling import sample_points
from shadow_frames import PsmRunner

TAU_MAX_LOCAL = 16.0  # one particle's cap (app/shadows/depth_map.py)


@pytest.fixture(params=("raster", "binned"))
def runner(ctx, shaders, request):
    """(Imported by the test modules that use it.) The particle-shadow pass on hand-made particles,
    once per psm.map_accumulate path: every test of the maps holds for the raster splat and for
    the binned compute sums (run_map sets the path unless a test names one)."""
    r = PsmRunner(ctx, shaders)
    r.map_accumulate = request.param
    yield r
    r.release()


@pytest.fixture
def path_runner(ctx, shaders):
    """The same pass once, for tests that name psm.map_accumulate themselves."""
    r = PsmRunner(ctx, shaders)
    yield r
    r.release()


def run_map(runner, mode, particles, light, **kw):
    """One frame of psm.mode=``mode`` at a 32² map (unless ``kw`` says), and its channels read back."""
    kw = {"psm__mode": mode, f"{mode}__resolution": 32,
          "psm__map_accumulate": getattr(runner, "map_accumulate", "raster"), **kw}
    frame = runner.run(particles, light_dir=light, **kw)
    return frame, runner.pass_.technique.map.read_channels()


def texel_taus(particles, volume, resolution):
    """(res, res, N) optical depth of each particle at each texel centre, and (N,) its depth."""
    uvw = volume.to_volume(particles.position)
    c = (np.arange(resolution) + 0.5) / resolution
    du = (c[None, :, None] - uvw[None, None, :, 0]) * volume.extent[0]
    dv = (c[:, None, None] - uvw[None, None, :, 1]) * volume.extent[1]
    q = (du * du + dv * dv) / particles.radius.astype(np.float64) ** 2
    k = np.clip(1.0 - q, 0.0, None)
    opacity = particles.alpha.astype(np.float64) * k * k
    with np.errstate(divide="ignore"):
        tau = np.minimum(-np.log1p(-opacity), TAU_MAX_LOCAL)
    return tau, np.clip(uvw[:, 2], 0.0, 1.0)


def fom_channels(tau, depth, terms, margin):
    z = margin + depth * (1 - 2 * margin)
    out = [tau.sum(-1)]
    for k in range(1, terms + 1):
        out += [(tau * np.cos(2 * np.pi * k * z)).sum(-1), (tau * np.sin(2 * np.pi * k * z)).sum(-1)]
    return np.stack(out)


def fom_tau(ch, d, terms, margin, sigma):
    """Optical depth in front of depth d in [0, 1]: the integral of the windowed series."""
    x = margin + d * (1 - 2 * margin)
    tau = ch[0] * x
    for k in range(1, terms + 1):
        w = 2 * np.pi * k
        tau = tau + sigma[k - 1] * (2 * ch[2 * k - 1] * np.sin(w * x) + 2 * ch[2 * k] * (1 - np.cos(w * x))) / w
    return np.clip(tau, 0.0, np.maximum(ch[0], 0.0))


def moments_channels(tau, depth):
    z = 2 * depth - 1
    return np.stack([(tau * z ** j).sum(-1) for j in range(5)])


def moments_fraction(b, z, bias, overestimation):
    """Hamburger 4-moment bound (Muenstermann et al. 2018, eq. for 4 power moments): the
    fraction of the distribution with normalized moments b (4,) before z, by solving the 3x3
    Hankel system for the kernel polynomial and weighting its roots."""
    b = (1 - bias) * np.asarray(b, np.float64) + bias * np.array([0.0, 0.375, 0.0, 0.375])
    hankel = np.array([[1, b[0], b[1]], [b[0], b[1], b[2]], [b[1], b[2], b[3]]])
    c = np.linalg.solve(hankel, [1.0, z, z * z])
    disc = max(c[1] ** 2 / (4 * c[2] ** 2) - c[0] / c[2], 0.0)
    z1, z2 = -c[1] / (2 * c[2]) - np.sqrt(disc), -c[1] / (2 * c[2]) + np.sqrt(disc)
    # Weights of the support points (z, z1, z2) from the Vandermonde system on moments 0..2.
    vander = np.array([[1, 1, 1], [z, z1, z2], [z * z, z1 * z1, z2 * z2]])
    w = np.linalg.solve(vander, [1.0, b[0], b[1]])
    return overestimation * w[0] + w[1] * (z1 < z) + w[2] * (z2 < z)


def moments_transmittance(ch, d, bias, overestimation):
    b0 = max(ch[0], 0.0)
    if d >= 1.0 or b0 < 1e-7:
        return np.exp(-b0)
    f = moments_fraction(ch[1:] / b0, 2 * d - 1, bias, overestimation)
    return np.exp(-b0 * np.clip(f, 0.0, 1.0))


def texel_points(volume, resolution, texels, depths):
    """World points at the centres of ``texels`` [(i, j), ...] (row j, column i) at each depth."""
    uvw = [((i + 0.5) / resolution, (j + 0.5) / resolution, d) for i, j in texels for d in depths]
    return volume.to_world(np.array(uvw, np.float64))


def assert_sound(channels, t):
    """Finite map and samples, T in [0, 1]."""
    assert np.isfinite(channels).all(), "NaN or Inf in the map"
    assert np.isfinite(t).all(), "NaN or Inf in the transmittance"
    assert t.min() >= 0.0 and t.max() <= 1.0, (t.min(), t.max())


def ray_points(volume, uv, n=64):
    """n world points along the light ray through volume coordinates ``uv``, depth 0.5/n .. 1 - 0.5/n."""
    z = (np.arange(n) + 0.5) / n
    return volume.to_world(np.stack([np.full(n, uv[0]), np.full(n, uv[1]), z], axis=1)), z


def layers_leak(runner, **kw) -> float:
    """The light leaked on assets/scenes/layers.toml (far-apart layers): max(T - T_ref) over 3
    light rays of 96 points, with a 64² map (``kw``: the technique and its settings)."""
    scene = load_scene(SCENE_DIR / "layers.toml")
    s = scene_settings(scene)
    p = particles_at(scene, s)
    light = light_direction(scene, s)
    frame = runner.run(p, light_dir=light, **{"moments__resolution": 64, **kw})
    worst = 0.0
    for uv in ((0.5, 0.5), (0.4, 0.6), (0.6, 0.45)):
        pts, _ = ray_points(frame["psm.volume"], uv, 96)
        exact = reference_transmittance(p.position, p.radius, p.alpha, light, pts)
        worst = max(worst, float((sample_points(frame, pts) - exact).max()))
    return worst
