"""Particle Shadow Mapping on llvmpipe (app/shadows/psm/): the technique through the pass, its
variants, the sampling convention, the 8-bit failure modes, and soundness at the extremes."""
import numpy as np
import pytest

from app.errors import GpuError
from app.shadows.sampling import sample_points
from app.reference.transmittance import reference_transmittance
from app.scene import scene_from_dict

from conftest import small_settings
from shadow_frames import (LIGHT, PsmRunner, cloud, make_particles, park_framebuffer,  # noqa: F401 (fixtures)
                           read_transmittance, shaders)


@pytest.fixture
def psm(ctx, shaders):
    runner = PsmRunner(ctx, shaders)
    yield runner
    runner.release()


def assert_sound(frame, particles):
    """No NaN/Inf, T in [0, 1], non-increasing along each ray, 1 in front of every particle."""
    tex = frame["psm.texture"]
    if tex.dtype == "f2":
        raw = np.frombuffer(tex.read(), np.float16)
        assert np.isfinite(raw).all() and raw.min() >= 0
    t = read_transmittance(frame)
    assert np.isfinite(t).all()
    assert t.min() >= 0.0 and t.max() <= 1.0
    assert (np.diff(t, axis=0) <= 0).all(), "transmittance increases along a light ray"
    # First slice per texel column that any particle's disc could touch (one texel margin).
    d, n = t.shape[0], t.shape[1]
    vol = frame["psm.volume"]
    uvw = vol.to_volume(particles.position)
    keep = particles.alpha > 0
    uvw, rad = uvw[keep], particles.radius[keep].astype(np.float64)
    first = np.full((n, n), d)
    if len(uvw):
        # The GPU finds the slice in float32: a centre within 1e-3 slices of a boundary may
        # land in the slice before.
        s = np.clip(np.floor(uvw[:, 2] * d - 1e-3), 0, d - 1).astype(int)
        x0 = np.clip(np.floor((uvw[:, 0] - rad / vol.extent[0]) * n) - 1, 0, n - 1).astype(int)
        x1 = np.clip(np.ceil((uvw[:, 0] + rad / vol.extent[0]) * n) + 1, 0, n - 1).astype(int)
        y0 = np.clip(np.floor((uvw[:, 1] - rad / vol.extent[1]) * n) - 1, 0, n - 1).astype(int)
        y1 = np.clip(np.ceil((uvw[:, 1] + rad / vol.extent[1]) * n) + 1, 0, n - 1).astype(int)
        span = int(max((x1 - x0).max(), (y1 - y0).max())) + 1
        if span <= 16:  # many small particles: loop over footprint offsets
            for dy in range(span):
                for dx in range(span):
                    ok = (x0 + dx <= x1) & (y0 + dy <= y1)
                    np.minimum.at(first, (y0[ok] + dy, x0[ok] + dx), s[ok])
        else:  # few large particles: loop over them
            assert len(s) <= 5000
            for i in range(len(s)):
                block = first[y0[i]:y1[i] + 1, x0[i]:x1[i] + 1]
                np.minimum(block, s[i], out=block)
    in_front = np.arange(d)[:, None, None] < first[None]
    assert (t[in_front] == 1.0).all(), "shadow in front of every particle"


# --- accuracy --------------------------------------------------------------------------------

def test_sampling_reads_the_documented_voxel_convention(psm):
    """One particle, centre in slice s: T = 1 up to the slice's near side, the particle's full
    factor from its far side on, a lerp inside it (psm/sample.glsl)."""
    p = make_particles([[0, 0, 0], [1.0, 0.2, 0.3]], radius=0.5, alpha=0.4)
    for fmt in ("rgba8", "optical_depth"):
        frame = psm.run(p, light_dir=(0, -1, 0), psm__format=fmt)
        vol = frame["psm.volume"]
        d = 64
        uvw0 = vol.to_volume(p.position[:1])[0]
        s = int(np.floor(uvw0[2] * d))
        ws = np.array([s - 1, s, s + 0.5, s + 1, s + 2, d]) / d
        pts = vol.to_world(np.stack([np.full(len(ws), uvw0[0]), np.full(len(ws), uvw0[1]), ws], axis=1))
        t = sample_points(frame, pts)
        # The exact centre factor, as the PSM stores it.
        centre = 0.6 if fmt == "optical_depth" else round(0.6 * 255) / 255
        texel = read_transmittance(frame)[:, int(uvw0[1] * 64), int(uvw0[0] * 64)]
        assert t[0] == pytest.approx(1.0) and t[1] == pytest.approx(1.0)
        assert t[3] == pytest.approx(texel[s], abs=0.01) and t[4] == pytest.approx(t[3], abs=1e-6)  # bilinear
        # Mid-slice: the lerp of the transmittances, for both formats (issue 36, item 3: a lerp of
        # tau, sqrt(t[3]) here, is the geometric mean, below it, and darkens a thick cloud's lit front).
        mid = (1 + t[3]) / 2
        assert t[2] == pytest.approx(mid, abs=2e-3)
        assert t[3] == pytest.approx(centre, abs=0.02)  # bilinear, near the disc centre


# --- variants that must not change the answer ------------------------------------------------

def test_coverage_and_clear_variants_give_the_same_psm(psm):
    # Two clusters in opposite corners: most coverage tiles are empty.
    p = make_particles(np.concatenate([cloud(300, 1, spread=(0.3, 0.3, 0.3), centre=(-3, 2, -3)).position,
                                       cloud(300, 2, spread=(0.3, 0.3, 0.3), centre=(3, 4, 3)).position]), 0.25, 0.3)
    for fmt in ("rgba8", "optical_depth"):
        by_path = {}
        for voxelize, clears in (("raster", ("compute", "raster")), ("compute", ("compute",))):
            results = {}
            for coverage in (True, False):
                for clear in clears:
                    frame = psm.run(p, psm__format=fmt, psm__coverage=coverage, psm__clear=clear,
                                    psm__voxelize=voxelize, psm__coverage_tiles=8)  # the talk's mask
                    results[coverage, clear] = read_transmittance(frame)
                    if coverage:
                        mask = np.frombuffer(frame["psm.coverage_mask"].read(), np.uint8).reshape(8, 8)
                    assert_sound(frame, p)
            ref = results[False, "compute"]
            for key, t in results.items():
                assert np.array_equal(t, ref), (fmt, voxelize, key)
            # The mask is conservative (every shadowed column is in a covered tile) and early
            # exit has empty tiles to skip.
            shadowed = (ref[-1] < 1.0).reshape(8, 8, 8, 8).any(axis=(1, 3))
            assert (mask[shadowed] == 255).all(), (fmt, voxelize)
            assert (mask == 0).sum() >= 16 and shadowed.sum() >= 2
            by_path[voxelize] = ref
        # Same texels and values on both paths; raster rounds each particle's factor to 8 bits
        # (rgba8) or half (optical depth) before blending, compute sums in fixed point.
        diff = np.abs(by_path["raster"] - by_path["compute"])
        assert diff.max() < 0.02 and diff.mean() < 1e-3, (fmt, diff.max(), diff.mean())


def test_compute_voxelization_is_deterministic_and_leaves_the_accumulator_zero(psm):
    """Integer atomics: the same PSM bit for bit whatever order particles run in, frame after
    frame (propagation resets the accumulator it read)."""
    p = cloud(2000, seed=3, alpha=0.4)
    first = read_transmittance(psm.run(p, psm__voxelize="compute"))
    shuffled = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    for coverage in (True, False):
        for particles in (p, shuffled, p):
            frame = psm.run(particles, psm__voxelize="compute", psm__coverage=coverage)
            assert np.array_equal(read_transmittance(frame), first)
    accum = np.frombuffer(psm.pass_.technique.accum.read(), np.uint32)
    assert accum.size == 64 * 64 * 64 and not accum.any()


def test_compute_occupancy_follows_particles_that_move_between_frames(psm):
    """Coverage on: the occupancy bits (and masks) of each frame are those of its particles, so
    alternating particle sets give exactly the coverage-off PSM every frame."""
    sets = [cloud(400, seed=s, alpha=0.4, centre=c) for s, c in ((1, (-2, 2, -2)), (2, (2, 4, 2)), (3, (0, 3, 0)))]
    want = [read_transmittance(psm.run(p, psm__voxelize="compute", psm__coverage=False)) for p in sets]
    for _ in range(2):
        for p, ref in zip(sets, want):
            frame = psm.run(p, psm__voxelize="compute", psm__coverage=True)
            assert np.array_equal(read_transmittance(frame), ref)
            assert not np.frombuffer(psm.pass_.technique.accum.read(), np.uint32).any()


def test_saturation_check_is_conservative():
    from app.shadows.psm.compute import may_saturate
    from app.shadows.psm.constants import ACCUM_SAT

    few = make_particles(np.zeros((100, 3)), 0.5, 0.5)
    assert not may_saturate(few)
    assert not may_saturate(make_particles(np.zeros((0, 3)), 0.5, 0.5))
    # 4096 opaque particles (tau 8 each) can reach 2^31 units in one voxel; 4095 cannot.
    assert may_saturate(make_particles(np.zeros((4096, 3)), 0.5, 1.0))
    assert not may_saturate(make_particles(np.zeros((4000, 3)), 0.5, 1.0))
    assert 4096 * 8 * 65536 == ACCUM_SAT


def test_compute_voxelization_saturates_instead_of_wrapping(psm):
    """Far more opaque particles in one voxel than 2^32 fixed-point units can count: the voxel
    saturates (T = 0 behind it), it never wraps around to light."""
    n = 20_000  # 20,000 x tau 8 x 2^16 = 1.0e10 units > 2^32
    p = make_particles(np.zeros((n, 3)), 0.5, 1.0)
    frame = psm.run(p, psm__voxelize="compute", light_dir=(0, -1, 0))
    t = read_transmittance(frame)
    assert np.isfinite(t).all() and t.min() >= 0.0 and t.max() <= 1.0
    assert (np.diff(t, axis=0) <= 0).all()
    assert t[-1, 32, 32] == 0.0 and t[0, 32, 32] == 1.0
    saturated = np.frombuffer(psm.pass_.technique.accum.read(), np.uint32)
    assert not saturated.any()  # reset by propagation, like every frame


@pytest.mark.parametrize("voxelize", ["raster", "compute", "binned"])
def test_finer_coverage_masks_give_the_same_psm_and_skip_more(psm, voxelize):
    p = make_particles(np.concatenate([cloud(300, 1, spread=(0.3, 0.3, 0.3), centre=(-3, 2, -3)).position,
                                       cloud(300, 2, spread=(0.3, 0.3, 0.3), centre=(3, 4, 3)).position]), 0.25, 0.3)
    ref = read_transmittance(psm.run(p, psm__coverage=False, psm__voxelize=voxelize))
    empty = {}
    for tiles in (8, 16, 32, 64, 8):
        frame = psm.run(p, psm__coverage_tiles=tiles, psm__voxelize=voxelize)
        assert np.array_equal(read_transmittance(frame), ref), tiles
        # 64 tiles on a 64-texel PSM: one tile per ray
        mask = np.frombuffer(frame["psm.coverage_mask"].read(), np.uint8).reshape(tiles, tiles)
        k = 64 // tiles
        shadowed = (ref[-1] < 1.0).reshape(tiles, k, tiles, k).any(axis=(1, 3))
        assert (mask[shadowed] == 255).all(), tiles  # conservative
        empty[tiles] = (mask == 0).mean()
    assert empty[8] < empty[16] < empty[32] <= empty[64]
    # Tiles above the resolution are refused by the settings (issue 36; tests/test_settings.py);
    # one tile per ray is the finest mask.
    frame = psm.run(p, psm__resolution=32, psm__depth=32, psm__coverage_tiles=32, psm__voxelize=voxelize)
    assert frame["psm.coverage_mask"].size == (32, 32)
    assert_sound(frame, p)


def test_live_switching_and_memory_budget(psm):
    p = cloud(400)
    sizes = {}
    for res, depth, fmt, cov in ((64, 64, "rgba8", True), (128, 32, "optical_depth", False), (32, 128, "rgba8", False),
                                 (64, 64, "optical_depth", True)):
        for voxelize in ("raster", "compute"):
            frame = psm.run(p, psm__resolution=res, psm__depth=depth, psm__format=fmt, psm__coverage=cov,
                            psm__voxelize=voxelize)
            tex = frame["psm.texture"]
            layers = depth // 4 + (cov if voxelize == "raster" else 0)  # raster's reserved coverage layer
            assert tex.size == (res, res, layers)
            array = res * res * layers * (8 if fmt == "optical_depth" else 4)
            # compute: + the r32ui accumulator (4 bytes a voxel) and a pair of 8x8 r32ui masks
            # and, with coverage, a pair of occupancy arrays: (res/8)^2 tiles x ceil(depth/32) words
            occupancy = 2 * (res // 8) ** 2 * -(-depth // 32) * 4
            mask = min(32, res) ** 2  # psm.coverage_tiles (default 32) per side, at most the resolution
            expected = (array + mask * cov if voxelize == "raster"
                        else array + (mask * 9 + occupancy) * cov + res * res * depth * 4)
            assert frame.stats["psm.memory_bytes"] == expected, voxelize
            sizes[res, depth, fmt] = frame.stats["psm.memory_bytes"]
            assert_sound(frame, p)
    # 512^2 x 512 RGBA8 needs 129 layers x 1 MiB: refused against a 100 MiB budget, by name.
    with pytest.raises(GpuError, match=r"psm.resolution=512 x psm.depth=512.*needs 129.0 MiB.*psm.memory_budget_mb=100"):
        psm.run(p, psm__resolution=512, psm__depth=512, psm__memory_budget_mb=100, psm__voxelize="raster")
    # ... and with the compute voxelization's 512 MiB accumulator beside the 128-layer array (it has
    # no reserved layer) and 0.5 MiB of masks and occupancy bits, against 600 MiB
    with pytest.raises(GpuError, match=r"R32UI accumulator.*needs 640.5 MiB.*psm.memory_budget_mb=600"):
        psm.run(p, psm__resolution=512, psm__depth=512, psm__memory_budget_mb=600, psm__voxelize="compute")
    assert psm.pass_.technique.layout.resolution == 64  # the refused size allocated nothing; the old PSM stays
    frame = psm.run(p)
    assert_sound(frame, p)


def test_keep_local_copies_the_voxelized_values_only_when_asked(psm):
    p = cloud(500, alpha=0.3)
    frame = psm.run(p)
    assert "psm.local" not in frame.resources
    for fmt in ("rgba8", "optical_depth"):
        frame = psm.run(p, psm__keep_local=True, psm__format=fmt)
        local, total = read_transmittance(frame, "psm.local"), read_transmittance(frame)
        assert local.min() < 0.9 and local.max() == 1.0
        # Propagation is the running product of the local values (stored at 8 bits or as half).
        assert np.abs(np.cumprod(local, axis=0) - total).max() < (0.01 if fmt == "rgba8" else 2e-3)


# --- the 8-bit failure modes, fixed by optical depth -------------------------------------------

def test_rgba8_loses_faint_particles_optical_depth_keeps_them(psm):
    """alpha * falloff < 1/510 rounds to 255: 200 faint particles in a column never dim it."""
    column = make_particles([[0, y, 0] for y in np.linspace(0, 10, 200)], radius=0.5, alpha=1e-3)
    centre = np.array([[0.0, -0.6, 0.0]])  # below the column, on the ray through every centre
    exact = reference_transmittance(column.position, column.radius, column.alpha, (0, -1, 0), centre)[0]
    assert exact == pytest.approx((1 - float(np.float32(1e-3))) ** 200, rel=1e-9)
    t8 = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__voxelize="raster"), centre)[0]
    tod = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__format="optical_depth",
                                    psm__voxelize="raster"), centre)[0]
    assert t8 == 1.0
    assert tod == pytest.approx(exact, abs=2e-3)
    # The compute voxelization sums the local values in fixed point and rounds to 8 bits once,
    # after propagation: rgba8 keeps the faint column too.
    t8c = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__voxelize="compute"), centre)[0]
    assert t8c == pytest.approx(exact, abs=3 / 255)


def test_rgba8_underflows_on_long_dense_rays_optical_depth_does_not(psm):
    column = make_particles([[0, y, 0] for y in np.linspace(0, 10, 64)], radius=0.5, alpha=0.5)
    points = np.array([[0.0, y, 0.0] for y in (3.0, 6.0, -0.6)])
    exact = reference_transmittance(column.position, column.radius, column.alpha, (0, -1, 0), points)
    assert (exact > 0).all() and exact[-1] < 1e-15
    t8 = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__voxelize="raster"), points)
    tod = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__format="optical_depth",
                                    psm__voxelize="raster"), points)
    assert (t8[1:] == 0.0).all()  # 8 bits hold nothing below 1/510
    assert (tod > 0).all()
    assert np.abs(np.log(tod) - np.log(exact)).max() < 0.05 * np.abs(np.log(exact)).max()


def test_rgba8_bands_smooth_shadows_optical_depth_does_not(psm):
    """A large faint particle: a smooth radial gradient of T in [0.95, 1] becomes 8-bit rings."""
    one = make_particles([[0, 0, 0]], radius=2.0, alpha=0.05)
    rows = {}
    for fmt in ("rgba8", "optical_depth"):
        frame = psm.run(one, light_dir=(0, -1, 0), psm__format=fmt)
        rows[fmt] = read_transmittance(frame)[-1, 32, :]  # far side, a row through the centre
    x = (np.arange(64) + 0.5) / 64 * 2 - 1  # texel centres, in radii
    q = x * x + ((32 + 0.5) / 64 * 2 - 1) ** 2
    exact = np.where(q < 1, 1 - 0.05 * np.clip(1 - q, 0, None) ** 2, 1.0)
    levels = {fmt: len(np.unique(np.round(r, 6))) for fmt, r in rows.items()}
    assert levels["rgba8"] <= 14 < 25 <= levels["optical_depth"]
    assert np.abs(rows["rgba8"] - exact).max() > 1 / 700
    assert np.abs(rows["optical_depth"] - exact).max() < 5e-4


# --- soundness at the extremes -----------------------------------------------------------------

@pytest.mark.parametrize("fmt", ["rgba8", "optical_depth"])
@pytest.mark.parametrize("alpha", [0.0, 1e-6, 1e-3, 0.5, 1.0])
def test_sound_for_every_alpha(psm, alpha, fmt):
    p = cloud(400, alpha=alpha)
    frame = psm.run(p, psm__format=fmt)
    assert_sound(frame, p)
    t = read_transmittance(frame)
    if alpha == 0.0:
        assert (t == 1.0).all()
    if alpha == 1.0:
        assert t.min() < 1e-4


@pytest.mark.parametrize("fmt", ["rgba8", "optical_depth"])
def test_sound_for_degenerate_particle_sets_and_lights(psm, fmt):
    cases = {
        "one particle": (make_particles([[1, 2, 3]], 0.4, 0.6), LIGHT),
        "all in one voxel": (make_particles(np.random.default_rng(0).normal(size=(1000, 3)) * 1e-3 + [0, 2, 0], 0.01, 0.05), LIGHT),
        "all at one point": (make_particles([[0, 2, 0]] * 300, 0.3, 0.5), LIGHT),
        "light straight down": (cloud(400), (0, -1, 0)),
        "light along an axis": (cloud(400), (1, 0, 0)),
    }
    # The default camera's forward direction, as the light: parallel to the view.
    scene_cam = scene_from_dict({}).camera
    from app import math3d
    eye = math3d.orbit_eye(scene_cam.target, scene_cam.distance, scene_cam.yaw_deg, scene_cam.pitch_deg)
    cases["light parallel to the camera"] = (cloud(400), np.asarray(scene_cam.target) - eye)
    for name, (p, light) in cases.items():
        frame = psm.run(p, light_dir=light, psm__format=fmt)
        assert_sound(frame, p)
        assert read_transmittance(frame).min() < 1.0, name


def test_points_outside_the_volume(psm):
    p = cloud(300, alpha=0.4)
    frame = psm.run(p, light_dir=(0, -1, 0))
    vol = frame["psm.volume"]
    uvw = np.array([[0.5, 0.5, -0.5], [-0.2, 0.5, 0.5], [0.5, 1.3, 0.5], [0.5, 0.5, 1.0], [0.5, 0.5, 7.0],
                    [0.5, 0.5, 40.0]])
    pts = np.concatenate([vol.to_world(uvw), [[1e7, -1e7, 3e6], [0, -1e6, 0]]])
    t = sample_points(frame, pts)
    assert np.isfinite(t).all() and (t >= 0).all() and (t <= 1).all()
    assert t[0] == 1.0 and t[1] == 1.0 and t[2] == 1.0  # before and beside the volume
    assert t[3] == t[4] == t[5] < 1.0  # beyond its far side: the far side's value
    assert t[6] == 1.0


def test_one_million_particles_at_a_small_psm(psm):
    p = cloud(1_000_000, seed=5, alpha=0.05, radius=0.15, spread=(2, 1, 2))
    frame = psm.run(p, psm__resolution=32, psm__depth=32)
    assert_sound(frame, p)
    assert read_transmittance(frame)[-1].min() < 1e-3  # the dense core is dark


def test_extreme_512x512x256(psm):
    p = cloud(300, alpha=0.3)
    frame = psm.run(p, psm__resolution=512, psm__depth=256, psm__voxelize="compute")
    tex = frame["psm.texture"]
    assert tex.size == (512, 512, 64)  # the compute path reserves no coverage layer
    assert frame.stats["psm.memory_bytes"] == 512 * 512 * 64 * 4 + 32 * 32 * 9 + 512 * 512 * 256 * 4 + 2 * 64 * 64 * 8 * 4
    assert_sound(frame, p)


# --- fetch variants -------------------------------------------------------------------------

def test_fetch_per_particle_renders_close_to_per_pixel(make_renderer, default_scene):
    images = {}
    for fetch in ("pixel", "particle"):
        r = make_renderer(default_scene, small_settings(default_scene, **{"psm.fetch": fetch, "ssao.enabled": False}))
        r.render()
        images[fetch] = r.read_color()[..., :3].astype(np.int32)
    diff = np.abs(images["pixel"] - images["particle"])
    assert 0 < diff.mean() < 3.0


