"""Exposure, tone mapping and sRGB encoding: the HDR scene into the final RGBA8 image."""
from __future__ import annotations

from app.frame import Frame, Pass, Resources
from app.gpu.state import NEUTRAL, FullscreenDraw
from app.gpu.uniforms import write_uniform


class OutputPass(Pass):
    name = "output"
    reads = ("hdr",)
    writes = ("color", "color.fbo")
    state = NEUTRAL

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.draw = FullscreenDraw(ctx, shaders, "scene/output.frag")
        self.res = Resources()

    def execute(self, frame: Frame):
        ctx = self.ctx
        if self.res.stale(frame.size):
            self.res.reset(frame.size)
            self.color = self.res.keep(ctx.texture(frame.size, 4))
            self.fbo = self.res.keep(ctx.framebuffer([self.color]))
        self.state.target(self.fbo)
        frame["hdr"].use(0)
        write_uniform(self.draw.program, "u_hdr", 0)
        write_uniform(self.draw.program, "u_exposure", float(frame.settings["render.exposure"]))
        self.draw.render()
        frame["color"] = self.color
        frame["color.fbo"] = self.fbo

    def release(self):
        self.draw.release()
        self.res.release()
