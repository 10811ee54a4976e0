"""psm.mode=external: the Crytek-style 2D R8 translucency map the talk compares PSM with, the
product of the particles' 1 - alpha * falloff (order-independent, no depth), drawn by the
raster splat's flat variant (app/shadows/raster_splat.py) in one step, psm.external, over the
volume the GPU fits from particles.bounds (step particles.fit, app/particles/fit.py, as the PSM:
no numpy particles in a frame). Sampled through shaders/shadows/external/sample.glsl with the
PsmVolume block; frame output psm.translucency."""
from __future__ import annotations

from app.frame import Frame, Resources
from app.particles.fit import FittedVolume, GpuVolumeFit
from app.shadows.psm.binding import PsmBinding
from app.shadows.raster_splat import RasterSplat
from app.shadows.technique import ParticleShadowTechnique, check_budget, register


class NoParams:
    """The external map has no parameter block of its own (binding 7 stays reserved for it)."""

    def bind(self):
        pass

    def release(self):
        pass


class ExternalBinding(PsmBinding):
    """The translucency texture and the GPU fit's PsmVolume block (bound as the PSM binds it)."""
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
        self.volume = GpuVolumeFit(ctx, shaders)  # the PsmVolume block, fitted on the GPU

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

    @classmethod
    def planned_memory_bytes(cls, settings, count: int) -> int:
        return settings["psm.resolution"] ** 2

    def build(self, frame: Frame) -> ExternalBinding:
        n = frame.settings["psm.resolution"]
        if self.res.stale(n):
            self._allocate(n, frame.settings["psm.memory_budget_mb"])
        with frame.step("particles.fit"):
            self.volume.fit(frame["particles.bounds"], frame.light_basis)
        frame["psm.volume"] = FittedVolume(self.volume, frame.light_basis)
        with frame.step("psm.external"):
            self.fbo.use()
            self.fbo.clear(1.0, 1.0, 1.0, 1.0)
            self.splat.draw(frame, self.volume, flat=True)
        frame["psm.translucency"] = self.translucency
        return ExternalBinding(self.translucency, NoParams(), self.volume)

    def release(self):
        self.res.release()
        self.resolution = 0
        self.splat.release()
        self.volume.release()
