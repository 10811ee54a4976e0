"""The PSM's light-space volume (app/shadows/psm/volume.py): fit, orientation, degenerate cases."""
import numpy as np
import pytest

from app.shadows.psm.volume import fit_particles, fit_volume


def _homogeneous(points, m):
    p = np.concatenate([np.asarray(points, np.float64), np.ones((len(points), 1))], axis=1)
    return p @ np.asarray(m, np.float64)


LIGHTS = [(-0.55, -1.0, -0.35), (0, -1, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1), (1e-9, -1, 0)]


@pytest.mark.parametrize("light", LIGHTS)
def test_fit_contains_every_disc_and_w_grows_along_the_light(light):
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(500, 3)) * [3, 1, 2] + [1, 4, -2]
    rad = rng.uniform(0.05, 0.5, 500)
    vol = fit_volume(pos, rad, light)
    assert vol.world_to_volume.dtype == np.float32 and vol.world_to_volume.shape == (4, 4)
    l = np.asarray(light, np.float64) / np.linalg.norm(light)
    assert np.allclose(vol.basis[2], l)
    # Each light-facing disc stays inside: its rim across the light, its centre along it.
    for sign in (-1, 1):
        for axis in vol.basis[:2]:
            uvw = _homogeneous(pos + sign * rad[:, None] * axis, vol.world_to_volume)[:, :3]
            assert uvw.min() > -1e-5 and uvw.max() < 1 + 1e-5
    # Tight: some disc's rim touches each face across the light, some centre each face along it.
    uvw = vol.to_volume(pos)
    r_uvw = rad[:, None] / vol.extent * [1, 1, 0]
    # Tight up to the float32 rounding margin the fit adds to stay conservative (app/shadows/psm/volume.py).
    assert np.allclose((uvw - r_uvw).min(axis=0), 0, atol=1e-5)
    assert np.allclose((uvw + r_uvw).max(axis=0), 1, atol=2e-6)
    # Along the light the volume spans the centres' depths exactly (no radius on either side).
    depth = pos @ l
    assert np.isclose(vol.extent[2], depth.max() - depth.min(), rtol=1e-5)
    # w = 0 nearest the light: moving along the light increases w, not u or v.
    a = _homogeneous(pos[:1], vol.world_to_volume)[0]
    b = _homogeneous(pos[:1] + 0.1 * l, vol.world_to_volume)[0]
    assert b[2] > a[2] and np.allclose(a[:2], b[:2], atol=1e-5)
    # The float32 matrix and the float64 mapping agree; the inverse undoes it.
    assert np.allclose(_homogeneous(pos, vol.world_to_volume)[:, :3], uvw, atol=2e-5)
    assert np.allclose(_homogeneous(_homogeneous(pos, vol.world_to_volume)[:, :3], vol.volume_to_world)[:, :3], pos, atol=1e-4)


@pytest.mark.parametrize("case", ["one", "one_point", "zero", "far_from_origin", "tiny"])
@pytest.mark.parametrize("light", [(0, -1, 0), (0, 0, 1), (-0.55, -1.0, -0.35)])
def test_degenerate_volumes_are_valid(case, light):
    pos = {"one": [[1, 2, 3]], "one_point": [[0.5, 2, -1]] * 1000, "zero": np.zeros((0, 3)),
           "far_from_origin": [[1e5, 2e5, -3e5], [1e5 + 1, 2e5, -3e5]], "tiny": [[0, 1, 0]] * 3}[case]
    rad = {"tiny": 1e-7}.get(case, 0.3)
    pos = np.asarray(pos, np.float64)
    vol = fit_volume(pos, np.full(len(pos), rad), light)
    for m in (vol.world_to_volume, vol.volume_to_world):
        assert np.isfinite(m).all()
    assert (vol.extent > 0).all()
    if len(pos):
        uvw = _homogeneous(pos, vol.world_to_volume)[:, :3]
        assert np.isfinite(uvw).all() and uvw.min() >= -1e-3 and uvw.max() <= 1 + 1e-3
    ident = np.asarray(vol.world_to_volume, np.float64) @ np.asarray(vol.volume_to_world, np.float64)
    assert np.allclose(ident, np.eye(4), atol=1e-3 * max(1.0, float(np.abs(pos).max(initial=0)) / 1e3))


def _volume_bytes(vol):
    return [np.asarray(getattr(vol, k)).tobytes() for k in ("world_to_volume", "volume_to_world", "basis", "lo", "extent")]


@pytest.mark.parametrize("n", [1, 500, 70_001])  # 70_001: several fit blocks, runs across their edges
@pytest.mark.parametrize("light", LIGHTS[:3])
def test_fit_by_radius_runs_equals_the_per_particle_fit(n, light):
    """A few runs of one radius (the emitters) take per-run minima; the fit is the same bits."""
    from app.scene import Particles

    rng = np.random.default_rng(n)
    pos = (rng.normal(size=(n, 3)) * [3, 1, 2] + [1, 4, -2]).astype(np.float32)
    rad = np.repeat(np.float32([0.3, 0.45, 0.3]), [n // 2, n // 4, n - n // 2 - n // 4])
    by_runs = Particles(pos, rad, rad, pos)
    per_particle = Particles(pos, rad, rad, pos, runs=())  # () = no usable runs
    assert by_runs.radius_runs() is not None and per_particle.radius_runs() is None
    assert _volume_bytes(fit_particles(by_runs, light)) == _volume_bytes(fit_particles(per_particle, light))
    assert _volume_bytes(fit_volume(pos, rad, light)) == _volume_bytes(fit_particles(per_particle, light))
    # Conservative and tight, as for any fit.
    vol = fit_particles(by_runs, light)
    uvw, r_uvw = vol.to_volume(pos), rad[:, None] / vol.extent * [1, 1, 0]
    assert (uvw - r_uvw).min() > -1e-5 and (uvw + r_uvw).max() < 1 + 1e-5
    axes = slice(3 if n > 1 else 2)  # one particle has no depth: the volume's thinnest box, centred on it
    assert np.allclose((uvw - r_uvw).min(axis=0)[axes], 0, atol=1e-5)


def test_light_basis_is_remembered_but_handed_out_as_a_copy():
    from app import math3d
    from app.shadows.psm.volume import light_basis

    a = light_basis((0.3, -1.0, 0.2))
    assert a.tobytes() == math3d.light_basis((0.3, -1.0, 0.2)).tobytes()
    a[:] = 0  # the caller's own array
    assert light_basis((0.3, -1.0, 0.2)).tobytes() == math3d.light_basis((0.3, -1.0, 0.2)).tobytes()
    assert light_basis((-0.0, -1.0, 0.0)).tobytes() == math3d.light_basis((-0.0, -1.0, 0.0)).tobytes()


def test_first_and_last_slices_receive_particles_on_the_default_scene(default_scene):
    """Fitted on the centres along the light, the volume wastes no slice: at D = 256 some
    particle's centre lands in slice 0 and some in slice 255 (each voxelization puts a
    particle in the slice floor(w * D) of its centre)."""
    from app.scene import light_direction, particles_at, scene_settings

    settings = scene_settings(default_scene)
    particles = particles_at(default_scene, settings)
    vol = fit_particles(particles, light_direction(default_scene, settings))
    depth = 256
    keep = particles.alpha > 0
    w = _homogeneous(particles.position[keep], vol.world_to_volume)[:, 2]  # the float32 matrix, as the GPU
    slices = np.clip(np.floor(w * depth), 0, depth - 1).astype(int)
    counts = np.bincount(slices, minlength=depth)
    assert counts[0] > 0 and counts[-1] > 0
    assert (counts > 0).mean() > 0.95  # and (nearly) every slice between
