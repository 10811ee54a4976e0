"""The voxelization's work, counted (app/shadows/psm/compute.py: count_splats, voxelize.comp
with PSM_COUNT_SPLATS): the accumulator's atomic adds, the occupancy bits' atomic ORs and the
particles that splat, against numpy's count of the same footprints in float64. The counting
dispatch writes nothing the next frame reads: the PSM it leaves is the one of a frame without it."""
import numpy as np
import pytest

from app.shadows.psm.constants import ACCUM_SCALE, ACCUM_TAU_MAX_LOCAL, OCCUPANCY_TILE
from shadow_frames import PsmRunner, cloud, make_particles, park_framebuffer, read_transmittance, shaders  # noqa: F401

EDGE = 1e-4  # in units of q = (d / r)^2 and of the fixed-point threshold: where float32 may decide either way


@pytest.fixture
def psm(ctx, shaders):
    runner = PsmRunner(ctx, shaders)
    yield runner
    runner.release()


def expected_counts(particles, volume, n, margin):
    """(adds, ors, particles) from the footprint's definition (shadows/psm/footprint.glsl): texel
    centres (i + 0.5) strictly inside the disc, whose fixed-point tau rounds to at least one unit;
    every occupancy tile of the texel box; each particle with alpha > 0 and a box on the grid.
    ``margin`` > 0 counts the boundary cases in, < 0 out."""
    adds = ors = splatted = 0
    uvw = volume.to_volume(particles.position)
    centres = np.arange(n) + 0.5
    for (u, v, _), r, a in zip(uvw, particles.radius.astype(np.float64), particles.alpha.astype(np.float64)):
        if not (a > 0 and r > 0):
            continue
        c = np.array([u, v]) * n
        rad = r / np.asarray(volume.extent[:2], np.float64) * n
        box = [np.flatnonzero(np.abs(centres - c[k]) <= rad[k]) for k in range(2)]
        if not all(len(b) for b in box):
            continue
        splatted += 1
        tiles = [b[-1] // OCCUPANCY_TILE - b[0] // OCCUPANCY_TILE + 1 for b in box]
        ors += tiles[0] * tiles[1]
        dx = (centres[box[0]] - c[0]) / rad[0]
        dy = (centres[box[1]] - c[1]) / rad[1]
        q = dx[None, :] ** 2 + dy[:, None] ** 2
        opacity = a * np.maximum(1.0 - q, 0.0) ** 2
        units = np.minimum(-np.log1p(-np.minimum(opacity, 1 - 1e-30)), ACCUM_TAU_MAX_LOCAL) * ACCUM_SCALE + 0.5
        adds += int(((q < 1.0 + margin) & (units >= 1.0 - margin)).sum())
    return adds, ors, splatted


@pytest.mark.parametrize("coverage", [False, True])
def test_counts_match_numpy(psm, coverage):
    p = cloud(300, seed=4, radius=0.4, alpha=0.3)
    frame = psm.run(p, psm__resolution=64, psm__depth=64, psm__voxelize="compute", psm__coverage=coverage)
    counts = psm.pass_.technique.count_splats(psm.buffer, p.count)
    assert psm.ctx.error == "GL_NO_ERROR"
    lo = expected_counts(p, frame["psm.volume"], 64, -EDGE)
    hi = expected_counts(p, frame["psm.volume"], 64, EDGE)
    assert lo[0] <= counts["accumulator_adds"] <= hi[0]
    assert lo[0] > 300 * 10  # the cloud's discs cover many texels each: the count is not trivially small
    assert counts["occupancy_ors"] == (lo[1] if coverage else 0)
    assert counts["particles"] == lo[2] == 300


def test_faint_edges_and_skipped_particles_are_not_counted(psm):
    """A particle of alpha 0 splats nothing; one so faint that only texels near its centre reach
    one fixed-point unit counts only those; a particle off the grid is impossible (the volume fits
    them all), so every visible particle counts."""
    # 0.6 + 0.5 rounds to one unit at the centre; a texel counts where the falloff keeps 0.5 / 0.6
    # of it: q <= 1 - sqrt(5 / 6), 8.7% of the disc
    faint = 0.6 / ACCUM_SCALE
    p = make_particles([[0, 3, 0], [1.0, 3.2, 0.5], [-1.0, 2.8, -0.4]], radius=0.8, alpha=0.2)
    p.alpha[:] = [0.0, faint, 0.4]
    frame = psm.run(p, psm__resolution=64, psm__depth=64, psm__voxelize="compute")
    counts = psm.pass_.technique.count_splats(psm.buffer, p.count)
    lo = expected_counts(p, frame["psm.volume"], 64, -EDGE)
    hi = expected_counts(p, frame["psm.volume"], 64, EDGE)
    assert counts["particles"] == 2
    assert lo[0] <= counts["accumulator_adds"] <= hi[0]
    vol = frame["psm.volume"]
    strong_only = expected_counts(make_particles([[-1.0, 2.8, -0.4]], radius=0.8, alpha=0.4), vol, 64, 0)[0]
    faint_disc = expected_counts(make_particles([[1.0, 3.2, 0.5]], radius=0.8, alpha=0.4), vol, 64, 0)[0]
    faint_adds = counts["accumulator_adds"] - strong_only
    assert 0.05 * faint_disc < faint_adds < 0.12 * faint_disc


@pytest.mark.parametrize("voxelize", ["compute", "binned", "raster"])
def test_counting_leaves_the_next_frame_alone(psm, voxelize):
    """Two frames with a count between them give the PSM of two frames without one; the count is
    the same whatever the voxelization (they share the footprint)."""
    p = cloud(200, seed=9, radius=0.35, alpha=0.25)
    kw = dict(psm__resolution=64, psm__depth=64, psm__voxelize=voxelize, psm__coverage=True)
    psm.run(p, **kw)
    plain = read_transmittance(psm.run(p, **kw))
    counts = psm.pass_.technique.count_splats(psm.buffer, p.count)
    after = read_transmittance(psm.run(p, **kw))
    assert psm.ctx.error == "GL_NO_ERROR"
    np.testing.assert_array_equal(after, plain)
    psm.run(p, psm__resolution=64, psm__depth=64, psm__voxelize="compute", psm__coverage=True)
    assert psm.pass_.technique.count_splats(psm.buffer, p.count) == counts
