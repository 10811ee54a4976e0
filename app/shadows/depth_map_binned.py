"""psm.map_accumulate=binned: a depth-function map (FOM, moments) summed in compute.

The raster splat (app/shadows/depth_map.py) adds each particle's values to the map with the
raster units' float blending: one light-facing quad per particle, every covered texel a
fragment that blends into 2-5 float targets. Here the PSM's binning (app/shadows/psm/binned.py:
bin.comp, bin_scan.comp) puts the particles into the bins of BIN_TILE^2-texel tiles of the map,
with one slice chunk, and shaders/shadows/depth_map/binned.comp runs one work group per tile:
its particles' values summed per texel in 64-bit fixed point (2^-40 units) in registers, each texel written
once through image stores. Per frame: step psm.bin (three dispatches), then the technique's
step (one dispatch). Integer sums make the map independent of the order the GPU runs
particles in (the raster path's float blending is ordered by primitive, so both are
deterministic); they also round once where float16 blending rounds at every particle.

The bins are sized from the particle count (``plan_grid``): at most BIN_BUDGET_FRACTION of the
map's bytes where BIN_SPLIT_MIN entries a particle allow (a 2D map is small: the bins often
exceed it), reported in ``memory_bytes`` with the map's.
"""
from __future__ import annotations

from app.gpu.interface import BlockBuffer
from app.particles.bindings import check_storage_block
from app.shadows.psm.binned import Bins, BinPlan, bin_particles, plan_grid
from app.shadows.psm.constants import BINS, PARAMS
from app.shadows.technique import check_budget

BIN_BUDGET_FRACTION = 1.0  # bins per byte of map, where the split allows
IMAGE_FORMATS = {("f4", 1): "r32f", ("f4", 2): "rg32f", ("f4", 4): "rgba32f",
                 ("f2", 1): "r16f", ("f2", 2): "rg16f", ("f2", 4): "rgba16f"}
BIN_DEFINES = {"PSM_COVERAGE": 0}  # bin.comp without the PSM's coverage mask


def plan_map_bins(resolution: int, map_bytes: int, count: int) -> BinPlan:
    """The bins of ``count`` particles over a resolution^2 map of ``map_bytes``."""
    return plan_grid(resolution, 1, map_bytes, count, BIN_BUDGET_FRACTION)


class BinnedAccumulation:
    """The bins and parameter blocks of the binned path of one DepthMap."""

    def __init__(self, ctx, shaders):
        self.ctx, self.shaders = ctx, shaders
        self.grid_params = BlockBuffer(ctx, PARAMS)  # the map's grid as bin.comp reads it: one slice
        self.bin_params = BlockBuffer(ctx, BINS)
        self.bins: Bins | None = None

    def _reserve(self, plan: BinPlan, map_bytes: int, count: int, budget_mb: int) -> Bins:
        """Bins for ``plan``: kept while they fit, else refused (before anything is allocated)
        over the memory budget with the map or over the GPU's largest storage block, or replaced."""
        if self.bins is not None and self.bins.fits(plan):
            return self.bins
        where = f"psm.map_accumulate=binned with {plan.capacity} bin entries for {count} particles"
        check_budget(self.ctx, map_bytes + plan.memory_bytes(), where, budget_mb, 0)  # 0: DepthMap.allocate checked the size
        check_storage_block(self.ctx, 4 * plan.capacity, count, "the depth map's bin entries")
        self.release_bins()
        self.bins = Bins(self.ctx, plan)
        return self.bins

    def accumulate(self, frame, textures, resolution: int, channels: int, map_bytes: int, step: str,
                   defines: dict, includes: dict) -> None:
        """Bin frame.particles and sum them into ``textures`` (the map's targets, written whole)."""
        ctx = self.ctx
        count = int(frame.particles.count)
        plan = plan_map_bins(resolution, map_bytes, count)
        bins = self._reserve(plan, map_bytes, count, frame.settings["psm.memory_budget_mb"])
        self.grid_params.write({"u_resolution": resolution, "u_depth_slices": 1, "u_layers": 1, "u_mask_layer": 0,
                                "u_mask_tiles": 1, "u_tile_texels": resolution})
        self.grid_params.bind()
        bin_particles(ctx, self.shaders, frame, self.bin_params, bins, plan, BIN_DEFINES)
        formats = {f"MAP_FORMAT_{i}": IMAGE_FORMATS[(t.dtype, t.components)] for i, t in enumerate(textures)}
        with frame.step(step):
            for i, tex in enumerate(textures):
                tex.bind_to_image(i, read=False, write=True)
            program = self.shaders.compute("shadows/depth_map/binned.comp",
                                           defines={"MAP_TARGETS": len(textures), "MAP_CHANNELS": channels,
                                                    **BIN_DEFINES, **formats, **defines}, includes=includes).program
            program.run(plan.tiles, plan.tiles, 1)
            # read by the consumers' samplers, by readbacks, by the raster path's clear and
            # blending should the setting change, and by the next frame's image stores
            ctx.memory_barrier(ctx.TEXTURE_FETCH_BARRIER_BIT | ctx.TEXTURE_UPDATE_BARRIER_BIT
                               | ctx.FRAMEBUFFER_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)

    def memory_bytes(self) -> int:
        return 0 if self.bins is None else self.bins.plan.memory_bytes()

    def release_bins(self):
        """Free the bins (the raster path holds none)."""
        if self.bins is not None:
            self.bins.release()
            self.bins = None

    def release(self):
        self.release_bins()
        self.grid_params.release()
        self.bin_params.release()
