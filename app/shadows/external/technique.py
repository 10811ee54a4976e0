"""psm.mode=external: the Crytek-style 2D R8 translucency map the talk compares PSM with, the
product of the particles' 1 - alpha * falloff (order-independent, no depth), drawn by the
raster splat's flat variant (app/shadows/raster_splat.py) in one step, psm.external. Sampled
through shaders/shadows/external/sample.glsl; frame output psm.translucency."""
from __future__ import annotations

import numpy as np

from app.frame import Frame, Resources
from app.gpu.interface import BlockBuffer, UniformBlock
from app.particles.fit import volume_values
from app.shadows.psm.constants import VOLUME
from app.shadows.psm.volume import fit_particles
from app.shadows.raster_splat import RasterSplat
from app.shadows.technique import ParticleShadowTechnique, TextureBinding, check_budget, register

SAMPLE = UniformBlock("shadows/external/sample_params.glsl", "ExternalSample", binding=7, fields=(
    ("u_ps_matrix", "mat4"),  # world -> volume coordinates, [0, 1]^3 inside
))


class ExternalBinding(TextureBinding):
    technique = "external"
    glsl = "shadows/external/sample.glsl"
    sampler = "u_translucency"


@register
class ExternalTechnique(ParticleShadowTechnique):
    mode = "external"
    settings_keys = ("psm.resolution", "psm.memory_budget_mb")
    writes = ("psm.volume", "psm.translucency")
    debug_views = ("receivers.transmittance",)  # no view shows the 2D map itself yet

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.res = Resources()
        self.resolution = 0
        self.splat = RasterSplat(ctx, shaders)
        self.sample_params = BlockBuffer(ctx, SAMPLE)
        self.volume_block = BlockBuffer(ctx, VOLUME)  # the splat's PsmVolume block, from the CPU fit

    def _allocate(self, n: int, budget_mb: int):
        check_budget(self.ctx, n * n, f"psm.mode=external at psm.resolution={n}", budget_mb, n)
        self.res.reset(n)
        self.resolution = n
        self.translucency = self.res.keep(self.ctx.texture((n, n), 1))
        self.translucency.filter = (self.ctx.LINEAR, self.ctx.LINEAR)
        self.translucency.repeat_x = self.translucency.repeat_y = False
        self.fbo = self.res.keep(self.ctx.framebuffer([self.translucency]))

    def memory_bytes(self) -> int:
        return self.resolution * self.resolution  # one R8 texture

    def build(self, frame: Frame) -> ExternalBinding:
        n = frame.settings["psm.resolution"]
        if self.res.stale(n):
            self._allocate(n, frame.settings["psm.memory_budget_mb"])
        volume = fit_particles(frame.particles, frame.light_dir, frame.light_basis)
        frame["psm.volume"] = volume
        with frame.step("psm.external"):
            self.fbo.use()
            self.fbo.clear(1.0, 1.0, 1.0, 1.0)
            self.volume_block.write(volume_values(volume))
            self.splat.draw(frame, self.volume_block, flat=True)
        frame["psm.translucency"] = self.translucency
        self.sample_params.write({"u_ps_matrix": np.asarray(volume.world_to_volume, np.float32)})
        return ExternalBinding(self.translucency, self.sample_params)

    def release(self):
        self.res.release()
        self.resolution = 0
        self.splat.release()
        self.sample_params.release()
        self.volume_block.release()
