"""A 2D light-space map that stores, per texel, a few numbers describing optical depth as a
function of depth along the light ray: shared by psm.mode=fom (Fourier coefficients) and
psm.mode=moments (power moments).

Accumulation: the raster splat's flat variant (app/shadows/raster_splat.py: one light-facing
quad per particle, a disc at its centre's depth, as in the PSM) draws through
shaders/shadows/depth_map/splat.frag, which computes the particle's optical depth
tau = -ln(1 - alpha * falloff) at the texel and asks the technique's GLSL (``contribution``,
included as shadows/depth_map/contribution.glsl) for its ``channels`` values; those go to up to
MAP_MAX_TARGETS float colour targets (4 channels each, the last with 1, 2 or 4) with additive
blending. A sum is order-independent up to float rounding (float blending is not associative),
so reversing the particle order changes a texel by a few ulps, never more. That is
psm.map_accumulate=raster (the default). psm.map_accumulate=binned sums the same values in
compute without atomics (app/shadows/depth_map_binned.py: the PSM's bins, then one work group
per tile adding in 64-bit fixed point in registers), bit-identical whatever the particle order.

Placement: the volume the GPU fits from particles.bounds (step particles.fit, app/particles/fit.py,
the PsmVolume block, as the PSM's): no numpy particles and no readback in a frame; frame
['psm.volume'] reads it back when a test or tool asks.

Sampling: ``DepthMapBinding`` binds the targets to ``u_map[MAP_MAX_TARGETS]`` (unused slots get
the first target again, so no slot points at a unit of another sampler type), the PsmVolume
block and the technique's parameter blocks; shaders/shadows/depth_map/fetch.glsl reads a channel.
"""
from __future__ import annotations

import numpy as np

from app.errors import GpuError
from app.frame import Resources
from app.gpu.interface import BlockBuffer, GlslConstants
from app.gpu.uniforms import write_uniform
from app.particles.fit import FittedVolume, GpuVolumeFit
from app.shadows.depth_map_binned import BinnedAccumulation, plan_map_bins
from app.shadows.psm.constants import TAU_MAX_LOCAL
from app.shadows.raster_splat import RasterSplat
from app.shadows.technique import MIB, ParticleShadowBinding, ParticleShadowTechnique

MAX_TARGETS = 5  # 2 * 8 + 1 Fourier channels in 4-channel targets
CONSTANTS = GlslConstants("shadows/depth_map/constants.glsl", {
    "MAP_MAX_TARGETS": MAX_TARGETS,  # size of the sampler array u_map
    "MAP_TAU_MAX_LOCAL": TAU_MAX_LOCAL,  # one particle's optical depth cap, the PSM's (optical_depth format)
}, doc="app/shadows/depth_map.py")
BYTES = {"f4": 4, "f2": 2}


def target_components(channels: int) -> list[int]:
    """Components of each colour target for ``channels`` values: 4s, then 1, 2 or 4 (RGB float
    targets are not colour-renderable in GL 4.5)."""
    full, rest = divmod(channels, 4)
    return [4] * full + ([{1: 1, 2: 2, 3: 4}[rest]] if rest else [])


def map_bytes(resolution: int, channels: int, dtype: str) -> int:
    return resolution * resolution * sum(target_components(channels)) * BYTES[dtype]


class DepthMapBinding(ParticleShadowBinding):
    """The targets as ``u_map[]``, one parameter block (a BlockBuffer written for the frame) and
    the PsmVolume block of the GPU fit (the light-space map's placement)."""

    def __init__(self, technique: str, glsl: str, textures, params, volume, includes=None, blocks=()):
        self.technique, self.glsl = technique, glsl
        self.textures, self.params, self.volume = list(textures), params, volume
        self.extra_includes = dict(includes or {})  # the technique's variant (renamed includes)
        self.blocks = tuple(blocks)  # more parameter blocks its GLSL reads

    @property
    def includes(self) -> dict:
        return {**super().includes, **self.extra_includes}

    def bind(self, program, first_unit: int) -> int:
        units = []
        for i in range(MAX_TARGETS):
            tex = self.textures[i] if i < len(self.textures) else self.textures[0]
            tex.use(first_unit + i)
            units.append(first_unit + i)
        # The driver keeps only the array elements the program can reach (fewer than
        # MAP_MAX_TARGETS where the loop's reads are folded away).
        declared = program.get("u_map", None)
        if declared is not None:
            write_uniform(program, "u_map", units[: declared.array_length])
        self.params.bind()
        self.volume.bind()
        for block in self.blocks:
            block.bind()
        return MAX_TARGETS


class DepthMap:
    """The targets, their framebuffer and the splat of one technique (see the module doc)."""

    def __init__(self, ctx, shaders, contribution: str, setting_prefix: str):
        self.ctx, self.shaders = ctx, shaders
        self.contribution = contribution  # the technique's GLSL: void map_contribution(...)
        self.prefix = setting_prefix  # "fom" or "moments", for messages
        self.res = Resources()
        self.splat = RasterSplat(ctx, shaders)
        self.binned = BinnedAccumulation(ctx, shaders)  # psm.map_accumulate=binned
        self.volume = GpuVolumeFit(ctx, shaders)  # the PsmVolume block, fitted on the GPU from particles.bounds
        self.textures: list = []
        self.key = None

    def allocate(self, resolution: int, channels: int, dtype: str, budget_mb: int) -> None:
        key = (resolution, channels, dtype)
        if not self.res.stale(key):
            return
        need = map_bytes(resolution, channels, dtype)
        where = f"psm.mode={self.prefix} at {self.prefix}.resolution={resolution} ({channels} values a texel)"
        if need > budget_mb * MIB:
            raise GpuError(f"{where} needs {need / MIB:.1f} MiB of GPU memory, over psm.memory_budget_mb={budget_mb}: "
                           f"lower {self.prefix}.resolution or raise psm.memory_budget_mb")
        max_size = self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 0)
        if resolution > max_size:
            raise GpuError(f"{self.prefix}.resolution={resolution} exceeds this GPU's largest texture ({max_size})")
        comps = target_components(channels)
        max_targets = self.ctx.info.get("GL_MAX_DRAW_BUFFERS", 8)
        if len(comps) > min(max_targets, MAX_TARGETS):
            raise GpuError(f"{where} needs {len(comps)} colour targets; this GPU draws to {max_targets}")
        self.res.reset(key)
        self.key = key
        self.textures = []
        for c in comps:
            tex = self.res.keep(self.ctx.texture((resolution, resolution), c, dtype=dtype))
            tex.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self.textures.append(tex)
        self.fbo = self.res.keep(self.ctx.framebuffer(self.textures))

    def memory_bytes(self) -> int:
        """The map's targets, and the bins of the binned path while it holds them."""
        return (0 if self.key is None else map_bytes(*self.key)) + self.binned.memory_bytes()

    def build(self, frame, step: str, defines: dict, includes: dict | None = None) -> FittedVolume:
        """Fit the volume on the GPU (as the PSM does: no numpy particles, no readback), then sum
        the particles into the targets: clear and splat (raster), or bin and sum (binned);
        returns the volume (read back only when asked)."""
        with frame.step("particles.fit"):
            self.volume.fit(frame["particles.bounds"], frame.light_basis)
        includes = {"shadows/depth_map/contribution.glsl": self.contribution, **(includes or {})}
        resolution, channels, _ = self.key
        if frame.settings["psm.map_accumulate"] == "binned":
            self.volume.bind()
            self.binned.accumulate(frame, self.textures, resolution, channels, map_bytes(*self.key), step,
                                   defines, includes)
            return FittedVolume(self.volume, frame.light_basis)
        self.binned.release_bins()
        with frame.step(step):
            self.fbo.use()
            self.fbo.clear(0.0, 0.0, 0.0, 0.0)
            self.splat.draw(frame, self.volume, flat=True, optical_depth=True, fragment="shadows/depth_map/splat.frag",
                            defines={"MAP_TARGETS": len(self.textures), "MAP_CHANNELS": channels, **defines},
                            includes=includes)
        return FittedVolume(self.volume, frame.light_basis)

    def read_channels(self):
        """(channels, res, res) float64: every channel of the map, for the tests."""
        out = []
        for tex in self.textures:
            v = np.frombuffer(tex.read(), np.float32 if tex.dtype == "f4" else np.float16)
            out.append(v.reshape(tex.height, tex.width, tex.components).astype(np.float64).transpose(2, 0, 1))
        return np.concatenate(out)[: self.key[1]]

    def release(self):
        self.res.release()
        self.key = None
        self.textures = []
        self.splat.release()
        self.binned.release()
        self.volume.release()


class DepthMapTechnique(ParticleShadowTechnique):
    """What FOM and the moments share: a DepthMap, a sample block whose fields include
    u_targets, frame outputs psm.volume and ``<mode>.map`` (the first target)."""

    contribution = ""  # the technique's GLSL of map_contribution()
    glsl = ""  # the technique's GLSL of particle_transmittance()
    sample_block = None  # its UniformBlock

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.map = DepthMap(ctx, shaders, self.contribution, self.mode)
        self.sample_params = BlockBuffer(ctx, self.sample_block)

    @classmethod
    def map_shape(cls, settings) -> tuple[int, int, str]:
        """(resolution, values a texel, texture dtype) of the map ``settings`` ask for."""
        raise NotImplementedError

    def memory_bytes(self) -> int:
        return self.map.memory_bytes()

    @classmethod
    def planned_memory_bytes(cls, settings, count: int) -> int:
        resolution, channels, dtype = cls.map_shape(settings)
        need = map_bytes(resolution, channels, dtype)
        if settings["psm.map_accumulate"] == "binned":
            need += plan_map_bins(resolution, need, count).memory_bytes()
        return need

    def splat(self, frame, defines: dict, params: dict,
              includes: dict | None = None, blocks=()) -> DepthMapBinding:
        """Allocate (if ``map_shape`` changed), splat the frame's particles, write the sample block
        (``params`` besides the target count) and return the binding; ``includes`` rename the
        technique's variant includes for the splat and the consumers alike, ``blocks`` (bound
        before the splat) are more parameter blocks both read."""
        for block in blocks:
            block.bind()
        self.map.allocate(*self.map_shape(frame.settings), frame.settings["psm.memory_budget_mb"])
        volume = self.map.build(frame, f"psm.{self.mode}", defines, includes)
        frame["psm.volume"] = volume
        frame[f"{self.mode}.map"] = self.map.textures[0]
        self.sample_params.write({"u_targets": len(self.map.textures), **params})
        return DepthMapBinding(self.mode, self.glsl, self.map.textures, self.sample_params, self.map.volume,
                               includes, blocks)

    def release(self):
        self.map.release()
        self.sample_params.release()
