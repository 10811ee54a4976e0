"""Particle Shadow Mapping (Part 1 of the talk), and the external translucency map it is
compared with.

psm.mode=psm with psm.voxelize=raster (the talk's), every frame:
  psm.clear      STEP 1: every voxel to "no shadow" (compute imageStore or raster clear, psm.clear)
  psm.voxelize   STEP 2: one point per particle -> GS light-facing quad -> layer slice / 4,
                 channel slice % 4, multiplicative (rgba8) or additive (optical_depth) blending;
                 with psm.coverage the GS also draws the coverage mask (second viewport, psm.coverage_tiles^2)
  psm.copy_local only with psm.keep_local: a copy of the local values for the debug views
  psm.propagate  STEP 3: compute, one thread per light ray, in place; rays of empty coverage
                 tiles exit at once
psm.voxelize=compute (the same texels and values, on every SM instead of the raster units):
  (no clear step: propagation leaves the accumulator and the next frame's mask at 0)
  psm.voxelize   one workgroup per particle adds its local optical depth to an r32ui
                 accumulator (res x res x D, fixed point, integer atomics: order-independent
                 and deterministic) and marks its coverage tiles (r32ui mask, one of a
                 pair that alternates by frame)
  psm.propagate  per ray: prefix sum of the accumulator -> the PSM array (rgba8 or
                 optical_depth, as above), and the accumulator back to 0 (the clear, folded
                 in); empty coverage tiles write "no shadow" without reading anything
  With psm.coverage the voxelization also sets occupancy bits per (8x8-ray tile, slice), and
  propagation reads (and resets) only the accumulator slices a particle touched.
STEP 4 (sampling) runs in the receivers' and particles' shaders through shaders/shadows/psm/sample.glsl,
bound by the ParticleShadowBinding this pass writes to frame['particle_shadow'].

psm.mode=external: psm.external renders the Crytek-style 2D R8 translucency map (product of
the particles' 1 - alpha * falloff, order-independent, no depth).

Frame outputs: particle_shadow, psm.volume (app.shadows.psm.volume.PsmVolume), psm.texture (the
propagated array; its last layer is the coverage mask when psm.coverage is on), psm.local
(psm.keep_local only), psm.coverage_mask (psm.coverage_tiles^2 R8, 1 = tile has a particle; psm.coverage only),
psm.translucency (external). frame.stats['psm.memory_bytes'] is the GPU memory of all of it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.errors import GpuError
from app.gpu.glext import set_viewports
from app.gpu.state import ADDITIVE_BLEND, MULTIPLY_BLEND, NEUTRAL, PipelineState
from app.frame import Frame, Pass, Resources
from app.gpu.uniforms import write_uniform
from app.shadows.binding import MODE_EXTERNAL, MODE_PSM, NoParticleShadow, ParticleShadowBinding
from app.shadows.psm.volume import fit_particles

MIB = 1 << 20


@dataclass(frozen=True)
class PsmLayout:
    """Sizes of the PSM textures for one set of settings; the resource key of the pass."""

    mode: str
    resolution: int
    depth_slices: int
    format: str  # rgba8 | optical_depth
    coverage: bool
    keep_local: bool
    voxelize: str = "raster"  # raster | compute
    coverage_tiles: int = 8  # mask tiles per side (the talk's 8x8), at most the resolution

    @classmethod
    def from_settings(cls, s) -> "PsmLayout":
        mode = s["psm.mode"]
        if mode == "external":  # only the 2D map: the 3D settings do not change its resources
            return cls(mode, s["psm.resolution"], 1, "r8", False, False)
        return cls(mode, s["psm.resolution"], s["psm.depth"], s["psm.format"], s["psm.coverage"], s["psm.keep_local"],
                   s["psm.voxelize"], min(s["psm.coverage_tiles"], s["psm.resolution"]))

    @property
    def occupancy_size(self) -> tuple[int, int]:
        """(tiles per side, words per tile) of the compute path's occupancy bits (psm/splat.glsl)."""
        return max(self.resolution // OCCUPANCY_TILE, 1), -(-self.depth_slices // 32)

    @property
    def tile_texels(self) -> int:
        """PSM texels per coverage tile side (both are powers of two)."""
        return max(self.resolution // self.coverage_tiles, 1)

    @property
    def accumulate(self) -> bool:
        """Compute voxelization into the r32ui accumulator (psm/splat.glsl)."""
        return self.mode == "psm" and self.voxelize == "compute"

    @property
    def slice_layers(self) -> int:
        return max(self.depth_slices // 4, 1)

    @property
    def layers(self) -> int:
        return self.slice_layers + (1 if self.coverage else 0)

    @property
    def optical_depth(self) -> bool:
        return self.format == "optical_depth"

    @property
    def bytes_per_texel(self) -> int:
        return 8 if self.optical_depth else 4

    def memory_bytes(self) -> int:
        """GPU memory of every texture and buffer this layout allocates."""
        if self.mode == "external":
            return self.resolution * self.resolution
        array = self.resolution * self.resolution * self.layers * self.bytes_per_texel
        total = array
        if self.keep_local:
            total += array if self.accumulate else 2 * array  # the copy (and its staging buffer)
        if self.coverage:
            total += self.coverage_tiles ** 2 * (9 if self.accumulate else 1)  # + a pair of r32ui masks
            if self.accumulate:
                w, words = self.occupancy_size
                total += 2 * w * w * words * 4  # the pair of occupancy arrays
        if self.accumulate:
            total += self.resolution * self.resolution * self.depth_slices * 4
        return total

    def describe(self) -> str:
        if self.mode == "external":
            return f"psm.mode=external at psm.resolution={self.resolution}"
        extra = ", psm.coverage" if self.coverage else ""
        extra += ", psm.keep_local" if self.keep_local else ""
        accum = (f" + {self.resolution}x{self.resolution}x{self.depth_slices} R32UI accumulator (psm.voxelize=compute)"
                 if self.accumulate else "")
        return (f"psm.resolution={self.resolution} x psm.depth={self.depth_slices} in psm.format={self.format}{extra} "
                f"({self.resolution}x{self.resolution}x{self.layers} {'RGBA16F' if self.optical_depth else 'RGBA8'} array{accum})")


def check_layout(ctx, layout: PsmLayout, budget_mb: int) -> None:
    """Refuse a layout over the memory budget or the GPU's limits, before anything is allocated."""
    need = layout.memory_bytes()
    if need > budget_mb * MIB:
        raise GpuError(f"{layout.describe()} needs {need / MIB:.1f} MiB of GPU memory, over "
                       f"psm.memory_budget_mb={budget_mb}: lower psm.resolution or psm.depth, or raise psm.memory_budget_mb")
    max_size = ctx.info.get("GL_MAX_TEXTURE_SIZE", 0)
    max_layers = ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 0)
    if layout.resolution > max_size:
        raise GpuError(f"psm.resolution={layout.resolution} exceeds this GPU's largest texture ({max_size})")
    layers = layout.depth_slices if layout.accumulate else layout.layers
    if layers > max_layers:
        raise GpuError(f"psm.depth={layout.depth_slices} needs {layers} array layers; this GPU allows {max_layers}")


ACCUM_SCALE = 65536.0      # psm/splat.glsl: fixed-point units per unit of optical depth
ACCUM_TAU_MAX_LOCAL = 8.0  # one particle's largest tau
ACCUM_SAT = 1 << 31        # where a voxel is clamped
OCCUPANCY_TILE = 8         # rays per occupancy tile side (propagate.comp's workgroup)


def may_saturate(particles) -> bool:
    """Whether any accumulator voxel could reach saturation this frame: each particle adds
    to a voxel at most once, and at most the units of the most opaque particle (alpha times
    a falloff <= 1). When not, voxelize.comp uses atomics whose result it never waits for."""
    count = int(particles.count)
    if count == 0:
        return False
    alpha = float(np.max(particles.alpha[:count]))
    tau = -math.log1p(-alpha) if alpha < 1.0 else math.inf
    units = min(tau, ACCUM_TAU_MAX_LOCAL) * ACCUM_SCALE + 2.0  # + float32 rounding on the GPU
    return count * units >= ACCUM_SAT


class ParticleShadowPass(Pass):
    name = "psm"
    reads = ("particles.buffer",)
    writes = ("particle_shadow", "psm.volume", "psm.texture", "psm.local", "psm.coverage_mask", "psm.translucency")
    times_own_steps = True

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.res = Resources()
        # Sampler types may not share a unit: each mode binds a real texture to one sampler
        # and a 1x1 white dummy of the other type to the other.
        self.dummies = NoParticleShadow(ctx)
        self.vao = None
        self._vao_key = None
        self.layout: PsmLayout | None = None

    def needed(self, frame: Frame) -> bool:
        return frame.settings["psm.mode"] != "off" and frame.particles.count > 0

    # -- resources ------------------------------------------------------------------------
    def _allocate(self, layout: PsmLayout):
        ctx = self.ctx
        check_layout(ctx, layout, self.budget_mb)
        self.res.reset(layout)
        self.layout = layout
        self.local = self.local_buffer = self.coverage_out = self.psm = self.translucency = None
        self.accum = None
        self.masks, self.occupancy = [], []
        n = layout.resolution
        if layout.mode == "external":
            self.translucency = self.res.keep(ctx.texture((n, n), 1))
            self._linear_clamped(self.translucency)
            self.fbo = self.res.keep(ctx.framebuffer([self.translucency]))
            return
        dtype = "f2" if layout.optical_depth else "f1"
        self.psm = self.res.keep(ctx.texture_array((n, n, layout.layers), 4, dtype=dtype))
        self._linear_clamped(self.psm)
        self.fbo = self.res.keep(ctx.framebuffer([self.psm]))
        if layout.coverage:
            t = layout.coverage_tiles
            self.coverage_out = self.res.keep(ctx.texture((t, t), 1))
            self.coverage_out.filter = (ctx.NEAREST, ctx.NEAREST)
        if layout.keep_local:
            self.local = self.res.keep(ctx.texture_array((n, n, layout.layers), 4, dtype=dtype))
            self._linear_clamped(self.local)
            if not layout.accumulate:  # the compute path's propagation writes it directly
                self.local_buffer = self.res.keep(ctx.buffer(reserve=n * n * layout.layers * layout.bytes_per_texel))
        if layout.accumulate:
            # Zero once; afterwards propagation leaves it zero for the next frame.
            self.accum = self.res.keep(ctx.texture_array((n, n, layout.depth_slices), 1, dtype="u4"))
            self.accum.filter = (ctx.NEAREST, ctx.NEAREST)
            zeros = np.zeros((n, n), np.uint32).tobytes()
            for layer in range(layout.depth_slices):
                self.accum.write(zeros, viewport=(0, 0, layer, n, n, 1))
            if layout.coverage:
                t = layout.coverage_tiles
                self.masks = [self.res.keep(ctx.texture((t, t), 1, bytes(4 * t * t), dtype="u4"))
                              for _ in range(2)]
                w, words = layout.occupancy_size
                self.occupancy = [self.res.keep(ctx.texture_array((w, w, words), 1, bytes(4 * w * w * words), dtype="u4"))
                                  for _ in range(2)]
                for tex in (*self.masks, *self.occupancy):
                    tex.filter = (ctx.NEAREST, ctx.NEAREST)

    def _linear_clamped(self, tex):
        tex.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
        tex.repeat_x = tex.repeat_y = False

    def _defines(self, layout: PsmLayout) -> dict:
        return {"PSM_OPTICAL_DEPTH": int(layout.optical_depth), "PSM_COVERAGE": int(layout.coverage),
                "PSM_EXTERNAL": int(layout.mode == "external"), "PSM_FROM_ACCUM": int(layout.accumulate),
                "PSM_KEEP_LOCAL": int(layout.keep_local)}

    def _voxelize_program(self, layout: PsmLayout):
        handle = self.shaders.program("shadows/psm/voxelize.vert", "shadows/psm/voxelize.frag", "shadows/psm/voxelize.geom",
                                      defines=self._defines(layout))
        buf = self._buffer
        key = (id(buf), id(handle), handle.generation)
        if self._vao_key != key:
            if self.vao is not None:
                self.vao.release()
            self.vao = self.ctx.vertex_array(handle.program, [(buf, "4f 4f", "in_position_radius", "in_color_alpha")])
            self._vao_key = key
        return handle.program

    # -- the frame ------------------------------------------------------------------------
    def execute(self, frame: Frame):
        s = frame.settings
        self.budget_mb = s["psm.memory_budget_mb"]
        layout = PsmLayout.from_settings(s)
        if self.res.stale(layout):
            self._allocate(layout)
        self._buffer = frame["particles.buffer"]
        volume = fit_particles(frame.particles, frame.light_dir)
        frame["psm.volume"] = volume
        frame.stats["psm.memory_bytes"] = layout.memory_bytes()
        if layout.mode == "external":
            self._external(frame, layout, volume)
        elif layout.accumulate:
            self._psm_compute(frame, layout, volume)
        else:
            self._psm(frame, layout, volume)

    def _draw_particles(self, frame, layout, volume, program, viewports):
        ctx = self.ctx
        write_uniform(program, "u_world_to_volume", volume.world_to_volume)
        write_uniform(program, "u_inv_extent", tuple(float(1.0 / e) for e in volume.extent))
        write_uniform(program, "u_depth_slices", int(layout.depth_slices))
        write_uniform(program, "u_mask_layer", int(layout.slice_layers))
        write_uniform(program, "u_mask_texel_uv", 1.0 / layout.coverage_tiles)
        # rgba8: dst * src, the talk's multiplicative blending; optical depth: dst + src. Both
        # are order-independent.
        PipelineState(blend=ADDITIVE_BLEND if layout.optical_depth else MULTIPLY_BLEND).apply(ctx)
        if viewports is not None:
            set_viewports(ctx, viewports)  # after fbo.use(), which resets every viewport
        self.vao.render(ctx.POINTS, vertices=frame.particles.count)
        if viewports is not None:
            n = layout.resolution
            set_viewports(ctx, [(0, 0, n, n)] * len(viewports))  # what moderngl believes is set
        NEUTRAL.apply(ctx)

    def _psm(self, frame: Frame, layout: PsmLayout, volume):
        ctx = self.ctx
        n = layout.resolution
        empty = 0.0 if layout.optical_depth else 1.0
        defines = self._defines(layout)
        with frame.step("psm.clear"):
            if frame.settings["psm.clear"] == "raster":
                self.fbo.use()
                self.fbo.clear(empty, empty, empty, empty)
            else:
                clear = self.shaders.compute("shadows/psm/clear.comp", defines=defines).program
                self.psm.bind_to_image(0, read=False, write=True)
                write_uniform(clear, "u_mask_layer", int(layout.slice_layers) if layout.coverage else -1)
                write_uniform(clear, "u_mask_tiles", int(layout.coverage_tiles))
                groups = math.ceil(n / 8)
                clear.run(groups, groups, layout.layers)
                ctx.memory_barrier(ctx.FRAMEBUFFER_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        with frame.step("psm.voxelize"):
            program = self._voxelize_program(layout)
            self.fbo.use()
            t = layout.coverage_tiles
            viewports = [(0, 0, t, t), (0, 0, n, n)] if layout.coverage else None
            self._draw_particles(frame, layout, volume, program, viewports)
        if layout.keep_local:
            with frame.step("psm.copy_local"):
                self.psm.read_into(self.local_buffer)
                self.local.write(self.local_buffer)
        with frame.step("psm.propagate"):
            self._propagate(layout, defines)
        self._publish(frame, layout, volume)

    def _propagate(self, layout: PsmLayout, defines: dict):
        """STEP 3 on either voxelization's data; the caller has bound what only its path reads
        (the accumulator, masks, occupancy, local copy)."""
        ctx = self.ctx
        propagate = self.shaders.compute("shadows/psm/propagate.comp", defines=defines).program
        ctx.memory_barrier(ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        self.psm.bind_to_image(0, read=True, write=True)
        if layout.coverage:
            self.coverage_out.bind_to_image(1, read=False, write=True)
        write_uniform(propagate, "u_layers", int(layout.slice_layers))
        write_uniform(propagate, "u_mask_layer", int(layout.slice_layers))  # raster voxelization only
        write_uniform(propagate, "u_tile_texels", layout.tile_texels)
        groups = math.ceil(layout.resolution / 8)
        propagate.run(groups, groups, 1)
        ctx.memory_barrier(ctx.TEXTURE_FETCH_BARRIER_BIT | ctx.SHADER_IMAGE_ACCESS_BARRIER_BIT
                           | ctx.TEXTURE_UPDATE_BARRIER_BIT | ctx.PIXEL_BUFFER_BARRIER_BIT)

    def _psm_compute(self, frame: Frame, layout: PsmLayout, volume):
        n = layout.resolution
        defines = self._defines(layout)
        tile_texels = layout.tile_texels
        if layout.coverage:
            self.masks.reverse()  # [this frame's, the next frame's]
            self.occupancy.reverse()
        with frame.step("psm.voxelize"):
            voxelize = self.shaders.compute("shadows/psm/voxelize.comp", defines=defines).program
            frame["particles.buffer"].bind_to_storage_buffer(0)
            self.accum.bind_to_image(0, read=True, write=True)
            if layout.coverage:
                self.masks[0].bind_to_image(1, read=False, write=True)
                self.occupancy[0].bind_to_image(2, read=True, write=True)
            write_uniform(voxelize, "u_may_saturate", may_saturate(frame.particles))
            write_uniform(voxelize, "u_world_to_volume", volume.world_to_volume)
            write_uniform(voxelize, "u_inv_extent", tuple(float(1.0 / e) for e in volume.extent))
            write_uniform(voxelize, "u_count", int(frame.particles.count))
            write_uniform(voxelize, "u_resolution", n)
            write_uniform(voxelize, "u_depth_slices", int(layout.depth_slices))
            write_uniform(voxelize, "u_tile_texels", tile_texels)
            count = frame.particles.count
            groups_x = min(count, 65535)
            voxelize.run(groups_x, -(-count // groups_x), 1)
        with frame.step("psm.propagate"):
            self.accum.bind_to_image(2, read=True, write=True)
            if layout.coverage:
                self.masks[0].bind_to_image(3, read=True, write=False)
                self.masks[1].bind_to_image(5, read=False, write=True)
                self.occupancy[0].bind_to_image(6, read=True, write=False)
                self.occupancy[1].bind_to_image(7, read=False, write=True)
            if layout.keep_local:
                self.local.bind_to_image(4, read=False, write=True)
            self._propagate(layout, defines)
        self._publish(frame, layout, volume)

    def _publish(self, frame: Frame, layout: PsmLayout, volume):
        frame["psm.texture"] = self.psm
        if layout.keep_local:
            frame["psm.local"] = self.local
        if layout.coverage:
            frame["psm.coverage_mask"] = self.coverage_out
        frame["particle_shadow"] = ParticleShadowBinding(
            MODE_PSM, self.psm, self.dummies.plain, volume.world_to_volume,
            depth_slices=layout.depth_slices, optical_depth=layout.optical_depth, bias_slices=0.0)

    def _external(self, frame: Frame, layout: PsmLayout, volume):
        with frame.step("psm.external"):
            program = self._voxelize_program(layout)
            self.fbo.use()
            self.fbo.clear(1.0, 1.0, 1.0, 1.0)
            self._draw_particles(frame, layout, volume, program, None)
        frame["psm.translucency"] = self.translucency
        frame["particle_shadow"] = ParticleShadowBinding(
            MODE_EXTERNAL, self.dummies.array, self.translucency, volume.world_to_volume)

    def release(self):
        if self.vao is not None:
            self.vao.release()
        self.vao = self._vao_key = None
        self.res.release()
        self.dummies.release()
