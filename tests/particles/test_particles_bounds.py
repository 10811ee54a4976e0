"""The GPU bounds reduction (app/particles/bounds.py) and the PSM volume fit on the GPU
(app/particles/fit.py) against numpy float64 and the CPU fit (app/shadows/psm/volume.py)."""
import numpy as np
import pytest

from app import math3d
from app.particles.bounds import ParticleBounds
from app.particles.fit import GpuVolumeFit
from app.shadows.psm.volume import fit_volume
from particle_records import record_buffer, records

EPS32 = float(np.finfo(np.float32).eps)
LIGHTS = [(-0.55, -1.0, -0.35), (0, -1, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1), (1e-9, -1, 0)]
VIEW_AXIS = np.float32([0.3, -0.5, 0.81])
TEXELS = 256  # the texel of "within a texel": 1 / psm.resolution across the light, 1 / psm.depth along


@pytest.fixture
def gpu(ctx):
    from app.gpu.programs import ShaderLibrary

    shaders = ShaderLibrary(ctx)
    bounds, fit = ParticleBounds(ctx, shaders), GpuVolumeFit(ctx, shaders)
    made = []

    def run(position, radius, light):
        basis = math3d.light_basis(light)
        data = records(position, radius)
        buf = record_buffer(ctx, data)
        made.append(buf)
        b32 = basis.astype(np.float32)
        axes = {"u_right": b32[0], "u_up": b32[1], "u_forward": b32[2], "u_view_axis": VIEW_AXIS}
        bounds.reduce(buf, len(data), axes)
        fit.fit(bounds, basis)
        assert ctx.error == "GL_NO_ERROR"
        return bounds, fit, basis

    yield run
    for obj in (*made, bounds, fit, shaders):
        obj.release()


def _cloud(n, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * [3, 1, 2] + [1, 4, -2]
    return pos.astype(np.float32), rng.uniform(0.05, 0.5, n).astype(np.float32)


def _extremes64(pos, rad, basis):
    """numpy float64: min/max of (c.right -+ r, c.up -+ r, c.forward, c.view) and max |coord| + r."""
    axes = np.concatenate([basis.astype(np.float32), VIEW_AXIS[None]]).astype(np.float64)  # the GPU's float32 axes
    d = np.asarray(pos, np.float64) @ axes.T
    r = np.abs(np.asarray(rad, np.float64))[:, None] * [1, 1, 0, 0]
    abs_max = (np.abs(np.asarray(pos, np.float64)).max(axis=1) + np.abs(rad)).max()
    return (d - r).min(axis=0), (d + r).max(axis=0), abs_max


@pytest.mark.parametrize("n", [1, 1000, 100_003])
@pytest.mark.parametrize("light", LIGHTS[:3])
def test_gpu_bounds_equal_numpy_float64_extremes_within_float32_rounding(gpu, n, light):
    pos, rad = _cloud(n)
    bounds, _, basis = gpu(pos, rad, light)
    got = bounds.read()
    lo, hi, abs_max = _extremes64(pos, rad, basis)
    tol = 4 * EPS32 * abs_max  # a float32 dot of three products and a radius
    assert not got["empty"]
    assert np.abs(got["lo"] - lo).max() <= tol and np.abs(got["hi"] - hi).max() <= tol
    assert got["abs_max"] == pytest.approx(abs_max, rel=2 * EPS32)


def test_gpu_bounds_do_not_depend_on_the_order_of_the_particles(ctx, gpu):
    pos, rad = _cloud(50_000)
    words = []
    for order in (np.arange(len(pos)), np.random.default_rng(9).permutation(len(pos)), np.arange(len(pos))[::-1]):
        bounds, _, _ = gpu(pos[order], rad[order], LIGHTS[0])
        words.append(bounds.buffer.read())
    assert words[0] == words[1] == words[2]


def test_no_particle_gives_empty_bounds_and_the_unit_cube(gpu):
    bounds, fit, basis = gpu(np.zeros((0, 3)), np.zeros(0), LIGHTS[0])
    got = bounds.read()
    assert got["empty"] and np.isposinf(got["lo"]).all() and np.isneginf(got["hi"]).all()
    vol = fit.read_volume(basis)
    cpu = fit_volume(np.zeros((0, 3)), np.zeros(0), LIGHTS[0])
    assert np.allclose(vol.lo, cpu.lo) and np.allclose(vol.extent, cpu.extent)


def _homogeneous(points, m):
    p = np.concatenate([np.asarray(points, np.float64), np.ones((len(points), 1))], axis=1)
    return p @ np.asarray(m, np.float64)


CASES = {"cloud": _cloud(2000), "one": ([[1, 2, 3]], [0.3]), "one_point": ([[0.5, 2, -1]] * 1000, [0.3] * 1000),
         "far_from_origin": ([[1e5, 2e5, -3e5], [1e5 + 1, 2e5, -3e5]], [0.3, 0.3]), "tiny": ([[0, 1, 0]] * 3, [1e-7] * 3)}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("light", LIGHTS)
def test_gpu_fit_contains_every_disc_and_is_within_a_texel_of_the_cpu_fit(gpu, case, light):
    pos, rad = (np.asarray(a, np.float32) for a in CASES[case])
    _, fit, basis = gpu(pos, rad, light)
    vol = fit.read_volume(basis)
    cpu = fit_volume(pos, rad, light, basis)
    assert vol.world_to_volume.dtype == np.float32 and np.isfinite(vol.world_to_volume).all()
    assert (vol.extent > 0).all()
    # Each light-facing disc inside: its rim across the light, its centre along it (as the CPU
    # fit's own test, app/shadows/psm/volume.py), through the float32 matrix the shaders use.
    # Tolerance: the CPU fit's test's 1e-5, plus float32 positions' rounding seen in uvw of a thin box.
    tol = 1e-5 + 8 * EPS32 * float(np.abs(pos).max()) / float(vol.extent.min())
    for sign in (-1, 1):
        for axis in basis[:2]:
            uvw = _homogeneous(pos + sign * rad[:, None] * axis, vol.world_to_volume)[:, :3]
            assert uvw.min() > -tol and uvw.max() < 1 + tol
    # No looser than the CPU fit by more than one texel on any side (and float32's resolution of
    # the coordinates, which far from the origin is coarser than a texel for both fits).
    texel = cpu.extent / TEXELS + 4 * EPS32 * np.abs(cpu.lo)
    assert (np.abs(vol.lo - cpu.lo) <= texel).all()
    assert (np.abs((vol.lo + vol.extent) - (cpu.lo + cpu.extent)) <= texel).all()
    # The matrix is the box: world -> uvw agrees with the float64 mapping of the read-back lo/extent.
    uvw64 = vol.to_volume(pos)
    assert np.allclose(_homogeneous(pos, vol.world_to_volume)[:, :3], uvw64, atol=2 * tol)


def test_a_frames_volume_is_read_back_only_when_asked_and_refused_after_the_next_fit(make_renderer, default_scene):
    from conftest import small_settings

    r = make_renderer(default_scene, small_settings(default_scene, **{"psm.voxelize": "compute"}))
    first = r.render()
    volume = first["psm.volume"]
    assert volume._volume is None  # nothing read in the frame
    cpu = fit_volume(first.particles.position, first.particles.radius, first.light_dir, first.light_basis)
    assert (np.abs(volume.lo - cpu.lo) <= cpu.extent / TEXELS).all()
    stale = r.render(1.0)["psm.volume"]
    r.render(2.0)
    with pytest.raises(RuntimeError, match="read it before rendering the next frame"):
        stale.lo


def test_records_over_the_gpus_largest_storage_block_are_refused_by_name(ctx):
    """llvmpipe's 128 MiB block holds 4M records: 16M particles (the schema's maximum) are refused
    with the count and the sizes, not read past the end."""
    from app.errors import GpuError
    from app.gpu.programs import ShaderLibrary
    from app.settings import MAX_PARTICLES

    limit = ctx.info["GL_MAX_SHADER_STORAGE_BLOCK_SIZE"]
    if 32 * MAX_PARTICLES <= limit:
        pytest.skip("this GPU holds the schema's largest particle count in one storage block")
    shaders = ShaderLibrary(ctx)
    bounds = ParticleBounds(ctx, shaders)
    try:
        with pytest.raises(GpuError, match=rf"particles.count={MAX_PARTICLES}: the particle records would be 488 MiB"):
            bounds.reduce(None, MAX_PARTICLES, {})
    finally:
        bounds.release()
        shaders.release()
