"""The compute voxelization's occupancy bits (shaders/shadows/psm/voxelize.comp, propagate.comp):
after each frame they are exactly the (8x8-ray tile, slice) blocks that frame's particles touch,
nothing left over from earlier frames."""
import numpy as np
import pytest

from app.shadows.psm.constants import DEPOSIT_MIN_RADIUS
from shadow_frames import PsmRunner, cloud, make_particles, park_framebuffer, shaders  # noqa: F401 (fixtures)

RAYS_PER_TILE = 8  # the occupancy tile: one propagation work group of 8x8 light rays
SLICES_PER_WORD = 32  # bit s % 32 of word s // 32
MARGIN = 1e-4  # in texels or slices: how far float32 on the GPU may put a boundary


@pytest.fixture
def psm(ctx, shaders):
    runner = PsmRunner(ctx, shaders)
    yield runner
    runner.release()


def touched_blocks(particles, volume, resolution, depth, margin):
    """{(tile_x, tile_y, slice)} the splats touch, from the splat's definition: a particle of
    alpha > 0 writes the texels whose centre (i + 0.5) / n lies within its radius of its centre
    on each axis across the light, in the one slice floor(w * D) of its centre. ``margin``
    (texels, slices) > 0 widens every boundary, < 0 narrows it."""
    blocks = set()
    uvw = volume.to_volume(particles.position)
    n = resolution
    for (u, v, w), r, a in zip(uvw, particles.radius.astype(np.float64), particles.alpha):
        if not a > 0:
            continue
        ranges = []
        for centre, r_uv in ((u, r / volume.extent[0]), (v, r / volume.extent[1])):
            centres = (np.arange(n) + 0.5) / n
            # the deposit's box: a disc of at least DEPOSIT_MIN_RADIUS texels (issue 36, footprint.glsl)
            inside = np.flatnonzero(np.abs(centres - centre) * n <= max(r_uv * n, DEPOSIT_MIN_RADIUS) + margin)
            ranges.append(inside)
        if not all(len(i) for i in ranges):
            continue
        slices = {int(np.clip(np.floor(w * depth + m), 0, depth - 1)) for m in (-margin, margin)}
        if margin < 0 and len(slices) > 1:
            continue  # too close to a slice boundary to say which: not certainly touched
        for s in slices:
            for ty in range(ranges[1][0] // RAYS_PER_TILE, ranges[1][-1] // RAYS_PER_TILE + 1):
                for tx in range(ranges[0][0] // RAYS_PER_TILE, ranges[0][-1] // RAYS_PER_TILE + 1):
                    blocks.add((tx, ty, s))
    return blocks


def occupancy_blocks(technique):
    """{(tile_x, tile_y, slice)} whose bit this frame's occupancy array holds."""
    tex = technique.occupancy[0]  # [this frame's, the next frame's] after build
    words = np.frombuffer(tex.read(), np.uint32).reshape(tex.layers, tex.height, tex.width)
    blocks = set()
    for word, ty, tx in zip(*np.nonzero(words)):
        bits = int(words[word, ty, tx])
        blocks.update((int(tx), int(ty), int(word) * SLICES_PER_WORD + b) for b in range(SLICES_PER_WORD) if bits >> b & 1)
    return blocks


def moving_frames():
    """Particle sets of a short animation: a cloud that drifts and shrinks, then a few
    particles in one corner (most tiles uncovered), then the cloud again."""
    rng = np.random.default_rng(13)
    base = cloud(300, seed=5, alpha=0.4, radius=0.25)
    frames = [make_particles(base.position + np.float32([0.7 * k, 0.2 * k, -0.5 * k]), 0.25 - 0.05 * k, 0.4)
              for k in range(3)]
    few = make_particles(rng.normal(size=(6, 3)) * 0.3 + [3, 1, 3], 0.2, 0.4)
    frames += [few, frames[0]]
    # Particles of alpha 0 touch nothing.
    frames.append(make_particles(np.concatenate([few.position, base.position[:50]]), 0.25,
                                 np.r_[np.full(6, 0.4), np.zeros(50)].astype(np.float32)))
    return frames


@pytest.mark.parametrize("resolution, tiles", [(64, 8), (128, 32)])  # coverage tiles of 8 and 4 texels
def test_occupancy_bits_are_exactly_this_frames_touched_blocks(psm, resolution, tiles):
    depth = 64
    seen = []
    for particles in moving_frames():
        frame = psm.run(particles, psm__voxelize="compute", psm__coverage=True, psm__resolution=resolution,
                        psm__depth=depth, psm__coverage_tiles=tiles)
        got = occupancy_blocks(psm.pass_.technique)
        surely = touched_blocks(particles, frame["psm.volume"], resolution, depth, -MARGIN)
        maybe = touched_blocks(particles, frame["psm.volume"], resolution, depth, MARGIN)
        assert surely and surely <= maybe
        assert surely <= got, f"touched blocks without a bit: {sorted(surely - got)[:5]}"
        assert got <= maybe, f"{len(got - maybe)} bits of blocks no particle of this frame touched"
        seen.append(frozenset(surely))
    assert all(a != b for a, b in zip(seen, seen[1:]))  # the touched set changes every frame
