"""The moments at the extremes (issue 36): on a thick cloud, float16 moments stored through the
quantization transform leave the moment space; the bound must then fail the way the bias makes it
fail (shaders/shadows/moments/sample.glsl raises the bias), never as full light in deep shadow.
Against the exact float64 reference (app/reference/transmittance.py), not the code under test."""
import numpy as np
import pytest

from app.reference.transmittance import reference_transmittance
from app.shadows.moments.reconstruction import transmittance
from app.shadows.sampling import sample_points

from depth_map_model import run_map, runner  # noqa: F401 (runner: a fixture)
from shadow_frames import cloud, park_framebuffer, shaders  # noqa: F401 (fixtures)

DOWN = (0.0, -1.0, 0.0)


def thick_cloud_points():
    """10,000 particles of radius 0.5, alpha 0.99, and 3,000 points within two radii of their
    centres (the documented cloud points), with the exact T there."""
    p = cloud(10000, seed=11, alpha=0.99, radius=0.5, spread=(2, 1, 2))
    rng = np.random.default_rng(8)
    idx = rng.integers(0, p.count, 3000)
    v = rng.normal(size=(3000, 3))
    v *= (rng.random((3000, 1)) ** (1 / 3)) * 2 * 0.5 / np.linalg.norm(v, axis=1, keepdims=True)
    pts = p.position[idx].astype(np.float64) + v
    return p, pts, reference_transmittance(p.position, p.radius, p.alpha, DOWN, pts)


@pytest.mark.parametrize("quantize", [True, False])
def test_float16_moments_never_light_deep_shadow(runner, quantize):
    p, pts, ref = thick_cloud_points()
    deep = ref < 0.5
    assert deep.sum() > 1500  # most of a thick cloud is in deep shadow
    frame, _ = run_map(runner, "moments", p, DOWN, moments__resolution=64, moments__precision="float16",
                       moments__quantize=quantize, moments__bias=5e-5)
    assert runner.ctx.error == "GL_NO_ERROR"
    t = sample_points(frame, pts)
    assert np.isfinite(t).all() and (t >= 0).all() and (t <= 1).all()
    # Before issue 36: 500-odd of these points read T = 1 exactly with quantization.
    assert not (t[deep] == 1.0).any()
    assert (t[deep] > 0.9).sum() <= 0.002 * deep.sum(), np.sort(t[deep])[-10:]
    # Where the exact T is below 0.01 the bound stays dark (the overestimation's side).
    assert np.median(t[ref < 0.01]) < 0.05


def test_the_float64_reference_raises_the_bias_where_the_moments_are_invalid():
    """Moments outside the moment space (b2 < b1^2: a negative variance) have no distribution; the
    reference raises the bias until they have one, and its bound stays within [0, 1]."""
    ch = np.array([2.0, 0.5, 0.1, 0.05, 0.3])  # b0 and unnormalized b1..b4: variance 0.05 - 0.0625 < 0
    t = [transmittance(ch, d, "power", 4, 5e-5, 0.25) for d in (0.1, 0.5, 0.9)]
    assert all(np.isfinite(t)) and all(np.exp(-2.0) <= x <= 1.0 for x in t)
    assert t[0] >= t[1] >= t[2] and t[2] < 0.5
