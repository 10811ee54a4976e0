"""The numpy closed form of the particles (app/particles/closed_form.py, app.scene.ParticleSystem)
against an independent form (particle_oracle.py: Python integers and float64)."""
from __future__ import annotations

import numpy as np
import pytest

from app.particles import closed_form
from app.scene import Emitter, ParticleSystem
from particle_oracle import particle_hash, particles as oracle_particles

DRIFT_SPHERE = Emitter(count=700, center=(1.0, 3.0, -2.0), extent=(2.0, 1.0, 1.5), shape="sphere", seed=5, motion=0.3)
DRIFT_BOX = Emitter(count=333, center=(-1.0, 2.0, 0.5), extent=(0.5, 2.0, 1.0), shape="box", radius=0.2, seed=0)
PLUME = Emitter(count=900, center=(0.0, 1.0, 0.0), extent=(0.3, 0.2, 0.3), kind="plume", radius=0.05, alpha=0.4,
                seed=2**31 - 1, motion=0.05, rise_speed=1.2, lifetime=5.0, spread=0.4, path_radius=0.6, path_speed=0.7)


@pytest.mark.parametrize("seed", [0, 7, 2**31 - 1])
@pytest.mark.parametrize("stream", [0, 5, 9])
def test_the_hash_is_lowbias32_in_uint32(seed, stream):
    index = np.array([0, 1, 2, 255, 256, 65_537, 1_000_003, 15_999_999], np.uint32)
    got = closed_form.particle_hash(seed, index, stream)
    assert got.dtype == np.uint32
    assert got.tolist() == [particle_hash(seed, int(i), stream) for i in index]
    u = closed_form.unit_float(got)
    assert u.dtype == np.float32 and u.tolist() == [(h >> 8) / 2**24 for h in got.tolist()]  # exact


def test_the_hash_spreads_uniform_numbers():
    u = closed_form.uniforms(3, 200_000, 0, 3)
    assert u.min() >= 0 and u.max() < 1
    assert np.allclose(u.mean(axis=1), 0.5, atol=0.005)
    assert abs(np.corrcoef(u)[0, 1]) < 0.01  # streams are independent


def test_sphere_spawn_is_uniform_in_the_ball():
    spawn = closed_form.unit_spawn("sphere", closed_form.uniforms(1, 200_000, 0, 3))
    r = np.linalg.norm(spawn, axis=0)
    assert r.max() <= 1 + 1e-6
    assert np.mean(r < 0.5) == pytest.approx(0.125, abs=0.005)  # volume fraction of the half-radius ball
    assert np.allclose(spawn.mean(axis=1), 0, atol=0.01)


@pytest.mark.parametrize("t", [0.0, 1.25, 37.5, 1234.5])
def test_particle_system_is_the_closed_form(t):
    emitters = [DRIFT_SPHERE, DRIFT_BOX, PLUME]
    p = ParticleSystem(emitters).at(t)
    idx, pos, alpha = oracle_particles(emitters, t)
    atol = 2e-4 if t > 100 else 2e-5  # float32 arguments of sin at large t
    np.testing.assert_allclose(p.position[idx], pos, rtol=0, atol=atol)
    np.testing.assert_allclose(p.alpha[idx], alpha, rtol=0, atol=1e-6)
    assert p.radius_runs() == ((0, 700, np.float32(0.35)), (700, 1033, np.float32(0.2)), (1033, 1933, np.float32(0.05)))
    assert np.array_equal(p.gpu_records()[:, 0:3], p.position) and np.array_equal(p.gpu_records()[:, 7], p.alpha)


def test_the_plume_rises_spreads_and_fades_with_age():
    p = ParticleSystem([PLUME]).at(3.0)
    x = np.float32(3.0) * np.float32(1 / PLUME.lifetime) + closed_form.uniforms(PLUME.seed, PLUME.count, 9, 1)[0]
    f = x - np.floor(x)
    young, old = f < 0.2, f > 0.8
    height = p.position[:, 1]
    assert height[old].mean() - height[young].mean() > 0.5 * PLUME.rise_speed * PLUME.lifetime
    assert p.alpha[old].max() < p.alpha[young].min()
    spread = lambda m: np.ptp(p.position[m][:, [0, 2]], axis=0).mean()
    assert spread(old) > 2 * spread(young)
