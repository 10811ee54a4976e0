"""psm.mode=psm: Particle Shadow Mapping (Part 1 of the talk).

psm.voxelize=raster (the talk's, app/shadows/psm/raster.py), every frame:
  psm.clear      STEP 1: every voxel to "no shadow" (compute imageStore or raster clear, psm.clear)
  psm.voxelize   STEP 2: one point per particle -> GS light-facing quad -> layer slice / 4,
                 channel slice % 4, multiplicative (rgba8) or additive (optical_depth) blending;
                 with psm.coverage the GS also draws the coverage mask (second viewport, psm.coverage_tiles^2)
  psm.copy_local only with psm.keep_local: a copy of the local values for the debug views
  psm.propagate  STEP 3: compute, one thread per light ray, in place; rays of empty coverage
                 tiles exit at once
psm.voxelize=compute (the same texels and values, on every SM instead of the raster units,
app/shadows/psm/compute.py):
  psm.voxelize   one workgroup per particle adds its local optical depth to an r32ui
                 accumulator (res x res x D, fixed point, integer atomics: order-independent
                 and deterministic) and marks its coverage tiles (r32ui mask, one of a
                 pair that alternates by frame)
  psm.propagate  per ray: prefix sum of the accumulator -> the PSM array (rgba8 or
                 optical_depth, as above), and the accumulator back to 0 (the clear, folded
                 in); empty coverage tiles write "no shadow" without reading anything
  With psm.coverage the voxelization also sets occupancy bits per (8x8-ray tile, slice), and
  propagation reads (and resets) only the accumulator slices a particle touched.
psm.voxelize=binned (STEPS 2-3 fused at the talk's memory footprint, app/shadows/psm/binned.py):
  psm.bin        particles binned by 8x8-ray light-space tile and 64-slice chunk: count per
                 bin (and, with psm.coverage, the mask), prefix sum, scatter of particle
                 indices (integer atomics on the bin counters only); a particle over more
                 tiles than the plan's split goes to its chunk's shared list instead
  psm.voxelize_propagate  one workgroup per tile, one thread per ray: per chunk, front to
                 back, its particles' fixed-point optical depth summed in shared memory (the
                 compute path's units: the same PSM bit for bit, whatever the particle order),
                 then the propagated texels written once; a chunk without particles writes the
                 ray's value without reading, so an empty tile writes "no shadow". No
                 accumulator, no clear; memory = the PSM + bins sized from the particle
                 count (at 256^3 rgba8 and 10K particles 1.2x the PSM; memory_bytes() counts them).
The volume (step particles.fit) is fitted on the GPU from frame['particles.bounds'] into the PsmVolume
block (app/particles/fit.py); frame['psm.volume'] reads it back only when asked.
STEP 4 (sampling) runs in the receivers' and particles' shaders through
shaders/shadows/psm/sample.glsl, bound by the PsmBinding that build() returns.

Frame outputs: psm.volume (app.shadows.psm.volume.PsmVolume), psm.texture (the propagated
array; for raster its last layer is reserved for the coverage mask when psm.coverage is on,
the mask in its corner and "empty" elsewhere; compute and binned have none), psm.local
(psm.keep_local only), psm.coverage_mask (psm.coverage_tiles^2 R8, 1 = tile has a particle; psm.coverage only).
"""
from __future__ import annotations

import numpy as np

from app.frame import Frame, Resources
from app.gpu.interface import BlockBuffer
from app.particles.fit import FittedVolume, GpuVolumeFit
from app.scene import effective_emitters
from app.shadows.psm import binned, compute, raster
from app.shadows.psm.binding import PsmBinding
from app.shadows.psm.constants import BINS, CONSTANTS, PARAMS, SAMPLE
from app.shadows.psm.layout import PsmLayout, check_layout
from app.shadows.psm.loss import precision_loss
from app.shadows.raster_splat import RasterSplat
from app.shadows.technique import ParticleShadowTechnique, check_budget, register


@register
class PsmTechnique(ParticleShadowTechnique):
    mode = "psm"
    settings_keys = ("psm.resolution", "psm.depth", "psm.format", "psm.coverage", "psm.coverage_tiles",
                     "psm.voxelize", "psm.clear", "psm.keep_local", "psm.memory_budget_mb")
    sized_by = ("psm.resolution", "psm.depth")
    writes = ("psm.volume", "psm.texture", "psm.local", "psm.coverage_mask")
    debug_views = ("psm.transmittance", "psm.local", "psm.coverage", "receivers.transmittance")

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.res = Resources()
        self.layout: PsmLayout | None = None
        self.splat = RasterSplat(ctx, shaders)
        self.params = BlockBuffer(ctx, PARAMS)
        self.sample_params = BlockBuffer(ctx, SAMPLE)
        self.bin_params = BlockBuffer(ctx, BINS)
        self.bins: binned.Bins | None = None  # buffers allocated for an earlier plan that fits this frame's
        self.bin_plan: binned.BinPlan | None = None  # this frame's
        self.volume = GpuVolumeFit(ctx, shaders)

    # -- resources ------------------------------------------------------------------------
    def _allocate(self, layout: PsmLayout):
        ctx = self.ctx
        check_layout(ctx, layout, self.budget_mb)
        self._release_bins()
        self.res.reset(layout)
        self.layout = layout
        self.local = self.local_buffer = self.coverage_out = self.accum = None
        self.masks, self.occupancy = [], []
        n = layout.resolution
        dtype = "f2" if layout.optical_depth else "f1"
        self.psm = self._linear_clamped(self.res.keep(ctx.texture_array((n, n, layout.layers), 4, dtype=dtype)))
        self.fbo = self.res.keep(ctx.framebuffer([self.psm]))
        if layout.layers > layout.slice_layers:
            # Each frame writes only the mask's corner of the reserved layer: the rest is set once
            # to "empty", so that readbacks and debug views never show undefined texels.
            self.psm.write(layout.empty_layer(), viewport=(0, 0, layout.slice_layers, n, n, 1))
        if layout.coverage:
            t = layout.coverage_tiles
            self.coverage_out = self.res.keep(ctx.texture((t, t), 1))
            self.coverage_out.filter = (ctx.NEAREST, ctx.NEAREST)
        if layout.keep_local:
            self.local = self._linear_clamped(self.res.keep(ctx.texture_array((n, n, layout.layers), 4, dtype=dtype)))
            if layout.voxelize == "raster":  # the compute paths' propagation writes it directly
                self.local_buffer = self.res.keep(ctx.buffer(reserve=n * n * layout.layers * layout.bytes_per_texel))
        if layout.accumulate:
            self._allocate_accumulator(layout)
        elif layout.binned and layout.coverage:
            self._allocate_masks(layout)

    def _allocate_accumulator(self, layout: PsmLayout):
        ctx, n = self.ctx, layout.resolution
        # Zero once; afterwards propagation leaves it zero for the next frame.
        self.accum = self.res.keep(ctx.texture_array((n, n, layout.depth_slices), 1, dtype="u4"))
        zeros = np.zeros((n, n), np.uint32).tobytes()
        for layer in range(layout.depth_slices):
            self.accum.write(zeros, viewport=(0, 0, layer, n, n, 1))
        if layout.coverage:
            self._allocate_masks(layout)
            w, words = layout.occupancy_size
            self.occupancy = [self.res.keep(ctx.texture_array((w, w, words), 1, bytes(4 * w * w * words), dtype="u4"))
                              for _ in range(2)]
        for tex in (self.accum, *self.masks, *self.occupancy):
            tex.filter = (ctx.NEAREST, ctx.NEAREST)

    def _allocate_masks(self, layout: PsmLayout):
        """The compute paths' pair of r32ui coverage masks, alternating by frame (zeroed once)."""
        t, ctx = layout.coverage_tiles, self.ctx
        self.masks = [self.res.keep(ctx.texture((t, t), 1, bytes(4 * t * t), dtype="u4")) for _ in range(2)]
        for tex in self.masks:
            tex.filter = (ctx.NEAREST, ctx.NEAREST)

    def _plan_bins(self, layout: PsmLayout, frame: Frame) -> None:
        """Bins for this frame's particles: kept while they fit, else refused over the budget
        (before anything is allocated) or replaced."""
        plan = self.bin_plan = binned.plan_bins(layout, int(frame.particles.count))
        if self.bins is not None and self.bins.fits(plan):
            return
        binned.check_shared_memory(self.ctx)
        need = layout.memory_bytes() + plan.memory_bytes()
        check_budget(self.ctx, need, f"{layout.describe()} with {plan.capacity} bin entries for "
                     f"{frame.particles.count} particles", self.budget_mb, layout.resolution, layout.layers,
                     layout.depth_slices)
        self._release_bins()
        self.bins = binned.Bins(self.ctx, plan)

    def _release_bins(self):
        if self.bins is not None:
            self.bins.release()
            self.bins = None

    def _linear_clamped(self, tex):
        tex.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        return tex

    def memory_bytes(self) -> int:
        """Every texture and buffer this technique holds (the bins included)."""
        if self.layout is None:
            return 0
        bins = self.bins.plan.memory_bytes() if self.bins is not None and self.layout.binned else 0
        return self.layout.memory_bytes() + bins

    @classmethod
    def planned_memory_bytes(cls, settings, count: int) -> int:
        layout = PsmLayout.from_settings(settings)
        return layout.memory_bytes() + (binned.plan_bins(layout, count).memory_bytes() if layout.binned else 0)

    def count_splats(self, particles_buffer, count: int) -> dict:
        """What the last frame's voxelization did, counted (app/shadows/psm/compute.py:
        count_splats): the bench's atomics count. Waits for the GPU."""
        if self.layout is None:
            raise RuntimeError("count_splats before the first frame: no grid or volume to count in")
        return compute.count_splats(self, particles_buffer, count)

    # -- the frame ------------------------------------------------------------------------
    def build(self, frame: Frame) -> PsmBinding:
        self.budget_mb = frame.settings["psm.memory_budget_mb"]
        layout = PsmLayout.from_settings(frame.settings)
        if self.res.stale(layout):
            self._allocate(layout)
        with frame.step("particles.fit"):  # not psm.*: psm.total stays the talk's clear + voxelize + propagate
            self.volume.fit(frame["particles.bounds"], frame.light_basis)
        self.volume.bind()
        frame["psm.volume"] = FittedVolume(self.volume, frame.light_basis)
        self._write_params(layout)
        defines = layout.defines
        if layout.binned:
            self._plan_bins(layout, frame)
            if layout.coverage:
                self.masks.reverse()  # [this frame's, the next frame's]
            binned.voxelize_propagate(self, frame, defines)
        elif layout.accumulate:
            if layout.coverage:
                self.masks.reverse()  # [this frame's, the next frame's]
                self.occupancy.reverse()
            with frame.step("psm.voxelize"):
                compute.voxelize(self, frame, defines)
        else:
            loss = precision_loss(frame.settings, effective_emitters(frame.scene, frame.settings)) if frame.scene else None
            if loss:  # the talk's 8-bit blending rounds faint particles away: said, not hidden (issue 36)
                frame.stats["psm.precision_loss"] = loss
            with frame.step("psm.clear"):
                raster.clear(self, frame, defines)
            with frame.step("psm.voxelize"):
                raster.voxelize(self, frame, self.volume)
            if layout.keep_local:
                with frame.step("psm.copy_local"):
                    raster.copy_local(self)
        if not layout.binned:
            with frame.step("psm.propagate"):
                self._propagate(layout, defines)
        frame["psm.texture"] = self.psm
        if layout.keep_local:
            frame["psm.local"] = self.local
        if layout.coverage:
            frame["psm.coverage_mask"] = self.coverage_out
        return PsmBinding(self.psm, self.sample_params, self.volume)

    def _write_params(self, layout: PsmLayout):
        self.params.write({"u_resolution": layout.resolution, "u_depth_slices": layout.depth_slices,
                           "u_layers": layout.slice_layers, "u_mask_layer": layout.slice_layers,
                           "u_mask_tiles": layout.coverage_tiles, "u_tile_texels": layout.tile_texels})
        self.params.bind()
        self.sample_params.write({"u_psm_depth": layout.depth_slices, "u_psm_optical_depth": int(layout.optical_depth)})

    def _propagate(self, layout: PsmLayout, defines: dict):
        """STEP 3 on either voxelization's data; the accumulator, this frame's mask and
        occupancy stay bound at their units from the compute voxelization."""
        ctx, c = self.ctx, CONSTANTS
        propagate = self.shaders.compute("shadows/psm/propagate.comp", defines=defines).program
        ctx.memory_barrier(ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        self.psm.bind_to_image(c["PSM_IMAGE_PSM"], read=True, write=True)
        if layout.coverage:
            self.coverage_out.bind_to_image(c["PSM_IMAGE_COVERAGE_OUT"], read=False, write=True)
        if layout.accumulate and layout.coverage:
            self.masks[1].bind_to_image(c["PSM_IMAGE_MASK_NEXT"], read=False, write=True)
            self.occupancy[1].bind_to_image(c["PSM_IMAGE_OCCUPANCY_NEXT"], read=False, write=True)
        if layout.accumulate and layout.keep_local:
            self.local.bind_to_image(c["PSM_IMAGE_LOCAL"], read=False, write=True)
        propagate.run(*layout.ray_groups, 1)
        # sampled, loaded by the next frame's passes, read back (glGetTexImage); the raster
        # path's pixel-buffer copy (psm.keep_local) reads this frame's splat, not this
        ctx.memory_barrier(ctx.TEXTURE_FETCH_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT
                           | ctx.TEXTURE_UPDATE_BARRIER_BIT)

    def release(self):
        self.res.release()
        self.layout = None
        self.splat.release()
        self.params.release()
        self.sample_params.release()
        self.bin_params.release()
        self._release_bins()
        self.volume.release()
