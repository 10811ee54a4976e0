"""psm.voxelize=binned (app/shadows/psm/binned.py) on llvmpipe: the same PSM as the compute path
(same footprints, same fixed-point sums: bit for bit), against the exact float64 reference,
independent of particle order, bounded bins, and memory at the talk's footprint."""
import numpy as np
import pytest

from app.errors import GpuError
from app.reference.transmittance import reference_transmittance
from app.scene import particles_at
from app.shadows.sampling import sample_points

from conftest import small_settings
from shadow_frames import (LIGHT, cloud, make_particles, park_framebuffer,  # noqa: F401 (fixtures)
                           read_transmittance, shaders)
from test_psm import assert_sound, psm  # noqa: F401 (the fixture)


def both_paths(psm, particles, light_dir=LIGHT, **settings):
    """(compute frame's PSM, binned frame) for the same particles and settings."""
    want = read_transmittance(psm.run(particles, light_dir, psm__voxelize="compute", **settings))
    frame = psm.run(particles, light_dir, psm__voxelize="binned", **settings)
    return want, frame


def bin_totals(psm):
    """(entries used this frame, the entries buffer's capacity, counts left for the next frame)."""
    bins = psm.pass_.technique.bins
    offsets = np.frombuffer(bins.offsets.read(), np.uint32)
    return int(offsets[-1]), bins.entries.size // 4, np.frombuffer(bins.counts.read(), np.uint32)


@pytest.mark.parametrize("fmt", ["rgba8", "optical_depth"])
@pytest.mark.parametrize("coverage", [True, False])
@pytest.mark.parametrize("res, depth", [(64, 64), (32, 4), (64, 16), (128, 32), (32, 128)])
def test_binned_equals_the_compute_path(psm, fmt, coverage, res, depth):
    """Depths 4..32 are less than one 64-slice chunk, 128 two; the same footprints and integer
    sums give the compute path's PSM bit for bit."""
    p = cloud(1500, seed=7, alpha=0.35)
    want, frame = both_paths(psm, p, psm__format=fmt, psm__coverage=coverage, psm__resolution=res,
                             psm__depth=depth)
    got = read_transmittance(frame)
    assert np.array_equal(got, want), (np.abs(got - want).max(), (got != want).sum())
    assert got.min() < 0.5
    assert_sound(frame, p)
    assert frame["psm.texture"].layers == depth // 4  # no reserved coverage layer
    used, capacity, counts = bin_totals(psm)
    assert 0 < used <= capacity and not counts.any()  # the scan left the counts 0 for the next frame


def test_particle_sets_at_the_extremes(psm):
    rng = np.random.default_rng(4)
    box = np.array([[x, y, z] for x in (-3, 3) for y in (0, 5) for z in (-3, 3)], np.float64)
    cases = {
        "one particle": make_particles([[0.5, 2, -0.3]], 0.4, 0.6),
        # The volume fits the discs: the corners' particles touch the grid's edges and corners.
        "edges and corners": make_particles(np.concatenate([box, (box[:4] + box[4:]) / 2]), 0.5, 0.5),
        # Radius 5 over a cloud of spread 1: every particle covers most of the grid and goes to
        # its chunk's shared list.
        "radius covering the grid": cloud(600, seed=2, alpha=0.02, radius=5.0, spread=(1, 1, 1)),
        "mixed sizes": make_particles(rng.normal(size=(800, 3)) * (2, 1, 2) + (0, 3, 0),
                                      rng.choice([0.05, 0.3, 3.0], 800), 0.3),
    }
    for name, p in cases.items():
        for fmt in ("rgba8", "optical_depth"):
            want, frame = both_paths(psm, p, psm__format=fmt)
            assert np.array_equal(read_transmittance(frame), want), (name, fmt)
            assert want.min() < 1.0, name
            assert_sound(frame, p)
    used, capacity, _ = bin_totals(psm)
    assert used <= capacity


def test_large_particles_take_one_entry_each(psm):
    """A particle over more tiles than the split goes to its chunk's shared list: 8K particles
    of radius 5 take 8K entries, not 8K x 64 tiles."""
    p = cloud(8192, seed=9, alpha=0.01, radius=5.0, spread=(1, 1, 1))
    want, frame = both_paths(psm, p, psm__resolution=64, psm__depth=32)
    used, capacity, _ = bin_totals(psm)
    assert used == 8192 <= capacity
    assert np.array_equal(read_transmittance(frame), want)
    assert want[-1].min() < 0.1


def test_no_particle_leaves_no_shadow(psm):
    """Particles that change nothing (alpha 0) bin nowhere: every tile writes "no shadow" without reading."""
    for fmt in ("rgba8", "optical_depth"):
        frame = psm.run(cloud(300, alpha=0.0), psm__voxelize="binned", psm__format=fmt)
        assert (read_transmittance(frame) == 1.0).all()
        assert bin_totals(psm)[0] == 0
        mask = np.frombuffer(frame["psm.coverage_mask"].read(), np.uint8)
        assert not mask.any()
    # 0 particles: the pass does not run (the renderer's neutral default stands).
    frame = psm.frame(make_particles(np.zeros((0, 3))), psm__voxelize="binned")
    assert not psm.pass_.needed(frame)


def test_coverage_mask_and_local_values_match_the_compute_path(psm):
    p = make_particles(np.concatenate([cloud(300, 1, spread=(0.3, 0.3, 0.3), centre=(-3, 2, -3)).position,
                                       cloud(300, 2, spread=(0.3, 0.3, 0.3), centre=(3, 4, 3)).position]), 0.25, 0.3)
    for tiles in (8, 32, 64):
        got = {}
        for v in ("compute", "binned"):  # (read before the next run reallocates the textures)
            frame = psm.run(p, psm__voxelize=v, psm__coverage_tiles=tiles, psm__keep_local=True)
            got[v] = (np.frombuffer(frame["psm.coverage_mask"].read(), np.uint8),
                      read_transmittance(frame, "psm.local"), read_transmittance(frame))
        mask = got["binned"][0]
        assert (mask == 0).any() and (mask == 255).any()
        for i in range(3):
            assert np.array_equal(got["binned"][i], got["compute"][i]), (tiles, i)


def test_particles_moving_between_frames(psm):
    """Counts, masks and bins are each frame's own: alternating particle sets give the compute
    path's PSM every frame."""
    sets = [cloud(400, seed=s, alpha=0.4, centre=c) for s, c in ((1, (-2, 2, -2)), (2, (2, 4, 2)), (3, (0, 3, 0)))]
    want = [read_transmittance(psm.run(p, psm__voxelize="compute")) for p in sets]
    for _ in range(2):
        for p, ref in zip(sets, want):
            frame = psm.run(p, psm__voxelize="binned")
            assert np.array_equal(read_transmittance(frame), ref)


def test_reversed_particle_order_gives_the_same_bits(psm):
    p = cloud(2000, seed=3, alpha=0.4)
    reversed_ = make_particles(p.position[::-1].copy(), p.radius[::-1].copy(), p.alpha[::-1].copy())
    for fmt in ("rgba8", "optical_depth"):
        first = psm.run(p, psm__voxelize="binned", psm__format=fmt)["psm.texture"].read()
        for particles in (reversed_, p, reversed_):
            assert psm.run(particles, psm__voxelize="binned", psm__format=fmt)["psm.texture"].read() == first


def test_against_the_exact_reference(psm):
    """Points in the cloud and on the ground, sampled from the PSM, against the float64
    transmittance; the faint column that 8-bit blending loses stays (fixed-point sums)."""
    p = cloud(600, seed=11, alpha=0.3)
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.normal(size=(300, 3)) * (2, 1, 2) + (0, 3, 0),
                             np.c_[rng.uniform(-4, 4, 200), np.zeros(200), rng.uniform(-4, 4, 200)]])
    exact = reference_transmittance(p.position, p.radius, p.alpha, LIGHT, points)
    for fmt in ("rgba8", "optical_depth"):
        t = sample_points(psm.run(p, psm__voxelize="binned", psm__format=fmt, psm__resolution=128,
                                  psm__depth=128), points)
        assert np.sqrt(np.mean((t - exact) ** 2)) < 0.03, fmt
        assert exact.min() < 0.5
    column = make_particles([[0, y, 0] for y in np.linspace(0, 10, 200)], radius=0.5, alpha=1e-3)
    centre = np.array([[0.0, -0.6, 0.0]])
    exact = reference_transmittance(column.position, column.radius, column.alpha, (0, -1, 0), centre)[0]
    t8 = sample_points(psm.run(column, light_dir=(0, -1, 0), psm__voxelize="binned"), centre)[0]
    assert exact < 0.83 and t8 == pytest.approx(exact, abs=3 / 255)


def test_memory_at_the_talks_footprint(psm, default_scene):
    """256^3 rgba8 on the default scene's particles: every allocation (added up here from the
    GL objects' own sizes) is counted, and the total is at most 1.25x the PSM itself."""
    s = small_settings(default_scene, **{"particles.count": 8192})
    p = particles_at(default_scene, s)
    frame = psm.run(p, psm__voxelize="binned", psm__resolution=256, psm__depth=256)
    t = psm.pass_.technique
    psm_bytes = 256 * 256 * (256 // 4) * 4
    tex = frame["psm.texture"]
    assert tex.width * tex.height * tex.layers * 4 == psm_bytes
    masks = sum(m.width * m.height * 4 for m in t.masks) + t.coverage_out.width * t.coverage_out.height
    bins = sum(b.size for b in (t.bins.counts, t.bins.offsets, t.bins.cursor, t.bins.entries))
    assert frame.stats["psm.memory_bytes"] == psm_bytes + masks + bins
    assert frame.stats["psm.memory_bytes"] <= 1.25 * psm_bytes
    assert t.accum is None
    used, capacity, _ = bin_totals(psm)
    assert 0 < used <= capacity
    assert read_transmittance(frame)[-1].min() < 0.5


def test_bins_over_the_budget_and_shared_memory_limits_are_refused(psm, monkeypatch):
    p = cloud(1_000_000, seed=5, alpha=0.05, radius=0.15)
    with pytest.raises(GpuError, match=r"psm.voxelize=binned.*bin entries for 1000000 particles.*psm.memory_budget_mb=2"):
        psm.run(p, psm__voxelize="binned", psm__memory_budget_mb=2)
    from app.shadows.psm import binned

    monkeypatch.setattr(binned, "get_integer", lambda ctx, pname: 16384)
    with pytest.raises(GpuError, match=r"needs 17920 bytes of compute shared memory.*allows 16384.*psm.voxelize=compute"):
        psm.run(cloud(100), psm__voxelize="binned")


def test_one_million_small_particles(psm):
    p = cloud(1_000_000, seed=5, alpha=0.05, radius=0.05, spread=(2, 1, 2))
    # 256², not 64²: since every sub-texel particle deposits (issue 36) a 64² tile of the cloud's
    # centre holds over 65,535 entries, and llvmpipe ends a shader's loops after 65,535
    # iterations in all (its loop limiter), so binned.comp would stop early there (on llvmpipe
    # only; 400K particles of radius 0.2 at 64² did so before issue 36 as well).
    want, frame = both_paths(psm, p, psm__resolution=256, psm__depth=32)
    assert np.array_equal(read_transmittance(frame), want)
    used, capacity, _ = bin_totals(psm)
    assert p.count <= used <= capacity  # every particle deposits (footprint.glsl), none is binned nowhere
    assert want[-1].min() < 0.1


def test_512x512x256_scans_bins_in_several_blocks(psm):
    """64^2 tiles x 4 chunks + 4 shared lists = 16,388 bins: five blocks of bin_scan.comp's
    4,096; the offsets are the running sum of the bins' sizes, and the PSM the compute path's."""
    p = cloud(3000, alpha=0.3, seed=8)
    want, frame = both_paths(psm, p, psm__resolution=512, psm__depth=256)
    assert np.array_equal(read_transmittance(frame), want)
    bins = psm.pass_.technique.bins
    offsets = np.frombuffer(bins.offsets.read(), np.uint32).astype(np.int64)
    assert len(offsets) == 64 * 64 * 4 + 4 + 1 == bins.plan.bins + 1
    sizes = np.diff(offsets)
    assert (sizes >= 0).all() and offsets[0] == 0 and sizes.sum() == offsets[-1] > 3000
    # every bin after the first block's 4,096 was reached: tiles of the far corner hold particles too
    assert sizes[4096:].sum() > 0


def test_bins_follow_the_particle_count_between_frames(psm):
    """Fewer, then many more, then fewer particles: the bins grow when they must and are kept
    while they fit; every frame's entries fit and its PSM is the compute path's."""
    for count in (200, 5000, 300):
        p = cloud(count, seed=count, alpha=0.3, radius=1.0)
        want, frame = both_paths(psm, p)
        assert np.array_equal(read_transmittance(frame), want), count
        used, capacity, _ = bin_totals(psm)
        plan = psm.pass_.technique.bin_plan
        assert 0 < used <= capacity and plan.capacity <= capacity and plan.split >= 4
