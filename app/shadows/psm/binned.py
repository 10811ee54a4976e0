"""psm.voxelize=binned: STEPS 2-3 fused, at the talk's memory footprint (issue 13).

Per frame, four compute dispatches and no clear:
  bin.comp (count)    one thread per particle: particles per (bin tile, slice chunk) bin;
                      with psm.coverage it also marks the coverage mask
  bin_scan.comp       one work group: the counts' exclusive prefix sum (each bin's first
                      entry), the scatter's cursors, the counts back to 0
  bin.comp (scatter)  each particle's index into its bins
  binned.comp         one work group per tile: the chunk's optical depth in shared memory,
                      then the propagated PSM texels, each written once

A bin tile is BIN_TILE^2 rays, a chunk BIN_CHUNK slices (app/shadows/psm/constants.py; the
chunk's units and the staged footprints take BIN_SHARED_BYTES of shared memory, checked
against GL_MAX_COMPUTE_SHARED_MEMORY_SIZE). A particle whose texel box touches k tiles
takes k entries while k <= split, else one entry in its chunk's shared list, which every
tile reads. The entries are bounded before anything runs (``BinPlan``): count x split, split
chosen so the bins stay within BIN_BUDGET_FRACTION of the PSM, but never under BIN_SPLIT_MIN
(a small particle straddles up to 4 tiles: a million of them take more than the fraction,
and memory_bytes() says so).
"""
from __future__ import annotations

from dataclasses import dataclass

from app.errors import GpuError
from app.gpu.glext import get_integer
from app.gpu.limits import grid
from app.shadows.psm.constants import (BIN_CHUNK, BIN_SHARED_BYTES, BIN_SPLIT_MIN, BIN_STAGE, BIN_TILE, CONSTANTS)

GL_MAX_COMPUTE_SHARED_MEMORY_SIZE = 0x8262
BIN_BUDGET_FRACTION = 0.2  # bins (entries + counters) per byte of PSM, where the split allows
ENTRY_GRANULE = 1 << 12  # entries are allocated in steps of 16 KiB (Bins.fits keeps them while within 2x)


@dataclass(frozen=True)
class BinPlan:
    tiles: int      # bin tiles per side
    chunks: int     # slice chunks
    split: int      # most tiles a particle is binned into one by one
    capacity: int   # entries

    @property
    def bins(self) -> int:
        return self.tiles * self.tiles * self.chunks + self.chunks  # + one shared list per chunk

    def counter_bytes(self) -> int:
        """counts + cursors (bins each) + offsets (bins + 1), 4 bytes a number."""
        return (3 * self.bins + 1) * 4

    def memory_bytes(self) -> int:
        return self.counter_bytes() + self.capacity * 4


def plan_bins(layout, count: int) -> BinPlan:
    """The bins of a frame of ``count`` particles for the PSM of ``layout``."""
    n = layout.resolution
    return plan_grid(n, layout.depth_slices, n * n * layout.slice_layers * layout.bytes_per_texel,
                     count, BIN_BUDGET_FRACTION)


def plan_grid(resolution: int, depth_slices: int, target_bytes: int, count: int, fraction: float) -> BinPlan:
    """Bins of ``count`` particles over a resolution^2 grid of depth_slices slices (1: a 2D map,
    app/shadows/depth_map.py), from the count alone (no volume: the GPU fits it,
    app/particles/fit.py, and a readback would stall the frame). A particle takes at most
    ``split`` entries, so count x split bounds them whatever the particles' sizes; the split
    keeps the bins within ``fraction`` of ``target_bytes`` where BIN_SPLIT_MIN allows."""
    tiles, chunks = -(-resolution // BIN_TILE), -(-depth_slices // BIN_CHUNK)
    counters = BinPlan(tiles, chunks, 1, 0).counter_bytes()
    budget_entries = max(int(fraction * target_bytes - counters) // 4, 0)
    split = min(max(budget_entries // max(count, 1), BIN_SPLIT_MIN), tiles * tiles)
    need = max(count * split, 1)
    return BinPlan(tiles, chunks, split, -(-need // ENTRY_GRANULE) * ENTRY_GRANULE)


def check_shared_memory(ctx) -> None:
    limit = get_integer(ctx, GL_MAX_COMPUTE_SHARED_MEMORY_SIZE)
    if BIN_SHARED_BYTES > limit:
        raise GpuError(f"psm.voxelize=binned needs {BIN_SHARED_BYTES} bytes of compute shared memory "
                       f"(BIN_CHUNK={BIN_CHUNK} slices x {BIN_TILE}x{BIN_TILE} rays, app/shadows/psm/constants.py); "
                       f"this GPU allows {limit} (GL_MAX_COMPUTE_SHARED_MEMORY_SIZE): use psm.voxelize=compute")


class Bins:
    """The bin buffers of one BinPlan: counts (zeroed once; bin_scan leaves them 0), offsets,
    cursors and entries."""

    def __init__(self, ctx, plan: BinPlan):
        self.plan = plan
        self.counts = ctx.buffer(bytes(4 * plan.bins))
        self.offsets = ctx.buffer(reserve=4 * (plan.bins + 1))
        self.cursor = ctx.buffer(reserve=4 * plan.bins)
        self.entries = ctx.buffer(reserve=4 * plan.capacity)

    def fits(self, plan: BinPlan) -> bool:
        """Reusable for ``plan``: same grid, room enough, and not over twice what it needs."""
        p = self.plan
        return ((p.tiles, p.chunks) == (plan.tiles, plan.chunks)
                and plan.capacity <= p.capacity <= 2 * plan.capacity)

    def bind(self):
        c = CONSTANTS
        self.counts.bind_to_storage_buffer(c["PSM_BIN_COUNTS_BUFFER"])
        self.offsets.bind_to_storage_buffer(c["PSM_BIN_OFFSETS_BUFFER"])
        self.cursor.bind_to_storage_buffer(c["PSM_BIN_CURSOR_BUFFER"])
        self.entries.bind_to_storage_buffer(c["PSM_BIN_ENTRIES_BUFFER"])

    def release(self):
        for b in (self.counts, self.offsets, self.cursor, self.entries):
            b.release()


def bin_particles(ctx, shaders, frame, bin_params, bins: Bins, plan: BinPlan, defines: dict) -> None:
    """Step psm.bin: count, prefix sum, scatter (shaders/shadows/psm/bin.comp, bin_scan.comp) of
    frame.particles into ``bins`` with ``plan``'s split (its entries fit the buffers, Bins.fits),
    over the grid of the PsmParams block bound now (the PSM's, or a 2D map's: one slice)."""
    count = int(frame.particles.count)
    bin_params.write({"u_bin_tiles": plan.tiles, "u_bin_chunks": plan.chunks, "u_bin_split": plan.split,
                      "u_bin_capacity": bins.plan.capacity, "u_bin_count": count})
    bin_params.bind()
    bins.bind()
    frame["particles.buffer"].bind_to_storage_buffer(CONSTANTS["PSM_PARTICLES_BUFFER"])
    groups = grid(-(-count // BIN_STAGE))  # one thread per particle
    with frame.step("psm.bin"):
        shaders.compute("shadows/psm/bin.comp", defines={**defines, "BIN_SCATTER": 0}).program.run(*groups, 1)
        # the counts, and the coverage mask the counting marks (read by binned.comp)
        ctx.memory_barrier(ctx.SHADER_STORAGE_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        shaders.compute("shadows/psm/bin_scan.comp", defines=defines).program.run(1, 1, 1)
        ctx.memory_barrier(ctx.SHADER_STORAGE_BARRIER_BIT)
        shaders.compute("shadows/psm/bin.comp", defines={**defines, "BIN_SCATTER": 1}).program.run(*groups, 1)
        ctx.memory_barrier(ctx.SHADER_STORAGE_BARRIER_BIT)


def voxelize_propagate(technique, frame, defines: dict) -> None:
    """Bin the particles, then voxelize and propagate every tile (technique: PsmTechnique,
    whose bins, PSM and masks are allocated for this frame's layout and bin_plan)."""
    t, ctx = technique, technique.ctx
    plan = t.bin_plan
    if t.layout.coverage:
        t.masks[0].bind_to_image(CONSTANTS["PSM_IMAGE_MASK"], read=True, write=True)
    bin_particles(ctx, t.shaders, frame, t.bin_params, t.bins, plan, defines)
    with frame.step("psm.voxelize_propagate"):
        t.psm.bind_to_image(CONSTANTS["PSM_IMAGE_PSM"], read=False, write=True)
        if t.layout.coverage:
            t.coverage_out.bind_to_image(CONSTANTS["PSM_IMAGE_COVERAGE_OUT"], read=False, write=True)
            t.masks[1].bind_to_image(CONSTANTS["PSM_IMAGE_MASK_NEXT"], read=False, write=True)
        if t.layout.keep_local:
            t.local.bind_to_image(CONSTANTS["PSM_IMAGE_LOCAL"], read=False, write=True)
        t.shaders.compute("shadows/psm/binned.comp", defines=defines).program.run(plan.tiles, plan.tiles, 1)
        ctx.memory_barrier(ctx.TEXTURE_FETCH_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT
                           | ctx.TEXTURE_UPDATE_BARRIER_BIT)  # no pixel-buffer object reads the PSM
