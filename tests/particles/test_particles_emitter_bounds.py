"""The emitters' analytic bound (app/particles/closed_form.emitter_bounds), which the opaque
shadow map fits to instead of the particles themselves: every particle's sphere lies inside it
at every time, and it is not much looser than the particles' own extremes."""
import numpy as np
import pytest

from app.particles.closed_form import emitter_bounds, emitters_bounds
from app.scene import Emitter, ParticleSystem, Particles

EMITTERS = {
    "sphere": [Emitter(count=4000, center=(1.0, 3.0, -2.0), extent=(3.0, 1.5, 2.0), motion=0.4, radius=0.3)],
    "box": [Emitter(count=4000, shape="box", center=(0.0, 1.0, 0.0), extent=(0.5, 2.0, 1.0), motion=0.0, radius=0.1)],
    "plume": [Emitter(count=4000, kind="plume", center=(2.0, 0.5, 0.0), extent=(0.2, 0.2, 0.2), radius=0.05,
                      rise_speed=1.5, lifetime=3.0, spread=0.4, path_radius=1.0, path_speed=0.7, motion=0.1)],
    "two": [Emitter(count=3000, seed=3), Emitter(count=0, center=(100.0, 0.0, 0.0)),
            Emitter(count=2000, seed=4, center=(-4.0, 6.0, 1.0), radius=0.8)],
}


@pytest.mark.parametrize("name", sorted(EMITTERS))
def test_every_particle_stays_inside_the_bound_at_every_time(name):
    emitters = EMITTERS[name]
    lo, hi = emitters_bounds(emitters)
    system = ParticleSystem(emitters)
    lo_seen, hi_seen = np.full(3, np.inf), np.full(3, -np.inf)
    for t in np.linspace(0.0, 40.0, 81):
        p = system.at(float(t))
        r = p.radius.astype(np.float64)[:, None]
        pos = p.position.astype(np.float64)
        lo_seen = np.minimum(lo_seen, (pos - r).min(axis=0))
        hi_seen = np.maximum(hi_seen, (pos + r).max(axis=0))
        assert np.all(pos - r >= lo) and np.all(pos + r <= hi), f"t={t}"
    # Not much looser than what the particles reach over the times sampled: a tenth of the size.
    size = hi - lo
    assert np.all(lo_seen - lo <= 0.1 * size) and np.all(hi - hi_seen <= 0.1 * size), (lo, lo_seen, hi, hi_seen)


def test_no_particles_no_bound():
    assert emitter_bounds(Emitter(count=0)) is None
    assert emitters_bounds([Emitter(count=0), Emitter(count=0)]) is None


def test_plain_particles_answer_with_their_own_bounds():
    p = Particles(np.float32([[0, 1, 2], [3, -1, 0]]), np.float32([0.5, 0.25]), np.float32([0.2, 0.7]),
                  np.zeros((2, 3), np.float32))
    lo, hi = p.conservative_bounds()
    np.testing.assert_array_equal(lo, [-0.5, -1.25, -0.25])
    np.testing.assert_array_equal(hi, [3.25, 1.5, 2.5])
    assert p.max_alpha() == pytest.approx(0.7)


def test_a_frame_asks_no_numpy_particles(make_renderer, default_scene):
    """The default frame (PSM, compute voxelization, the opaque shadow map) evaluates no particle
    on the CPU: bounds, fit and sort are the GPU's, the shadow map fits the emitters' bound."""
    from conftest import small_settings

    r = make_renderer(default_scene, small_settings(default_scene))
    frame = r.render(1.0)
    assert frame.stats["passes_run"][:2] == ["bounds", "shadow_map"]
    assert not frame.stats["particles.cpu_evaluated"]
    assert r.ctx.error == "GL_NO_ERROR"
