"""Exposure, tone mapping and sRGB encoding: the HDR scene into the final RGBA8 image."""
from __future__ import annotations

from app.passes.base import Frame, Pass, Resources, fullscreen_triangle, write_uniform


class OutputPass(Pass):
    name = "output"
    reads = ("hdr",)
    writes = ("color",)

    def __init__(self, ctx, shaders):
        super().__init__(ctx, shaders)
        self.program = shaders.program("common/fullscreen.vert", "scene/output.frag")
        self.res = Resources()
        self.vao = None
        self._gen = None

    def execute(self, frame: Frame):
        ctx = self.ctx
        if self.res.stale(frame.size):
            self.res.reset(frame.size)
            self.color = self.res.keep(ctx.texture(frame.size, 4))
            self.fbo = self.res.keep(ctx.framebuffer([self.color]))
        if self._gen != self.program.generation:
            if self.vao is not None:
                self.vao.release()
            self.vao = fullscreen_triangle(ctx, self.program.program)
            self._gen = self.program.generation
        self.fbo.use()
        ctx.disable(ctx.DEPTH_TEST | ctx.BLEND)
        frame["hdr"].use(0)
        write_uniform(self.program.program, "u_hdr", 0)
        write_uniform(self.program.program, "u_exposure", float(frame.settings["render.exposure"]))
        self.vao.render(vertices=3)
        frame["color"] = self.color
        frame["color.fbo"] = self.fbo

    def release(self):
        if self.vao is not None:
            self.vao.release()
        self.res.release()
